//! The messages of `handover live`'s WebSocket (`/ws`), one JSON object a text message, each
//! with a `type` (docs/live.md lists them with their fields, rates and limits).

use serde::Deserialize;

/// Largest client message the server reads [bytes]; a longer one gets an error message.
pub const MAX_MESSAGE_BYTES: usize = 4096;

/// Largest WebSocket message the connection accepts at all [bytes]; beyond it the connection
/// is closed (a client that sends it is not the page).
pub const MAX_FRAME_BYTES: usize = 64 * 1024;

/// Client messages a connection may send in any second (a burst of as many, refilled evenly);
/// the ones beyond are answered by one error message and not acted on.
pub const MAX_MESSAGES_PER_SECOND: f64 = 100.0;

/// The interval between the server's state messages [s] (50 Hz), which is also the interval at
/// which the simulation is advanced to the wall clock.
pub const STATE_INTERVAL: f64 = 0.02;

/// The largest load a person's hand may command [kg] (about three times the paper's object).
pub const MAX_LOAD: f64 = 0.25;

/// The largest grip force a person's hand may command [N].
pub const MAX_GRIP_FORCE: f64 = 10.0;

/// The pace range: simulated seconds per wall-clock second.
pub const SPEED_RANGE: (f64, f64) = (0.05, 20.0);

/// The range of the Coulomb friction coefficient μ the page may choose.
pub const MU_RANGE: (f64, f64) = (0.05, 5.0);

/// Most simultaneous connections (each runs a simulation).
pub const MAX_SESSIONS: usize = 8;

/// A message from the page.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMessage {
    /// (Re)start a try with these settings (absent ones: as the current try's).
    Start {
        /// A preset with a receiver.
        preset: Option<String>,
        /// `receiver-initiated` (the proposed strategy) or `giver-initiated`.
        giver: Option<String>,
        /// `ideal` or `coulomb`.
        friction: Option<String>,
        /// Coulomb friction coefficient μ [-].
        mu: Option<f64>,
        /// Simulated seconds per wall-clock second [-].
        speed: Option<f64>,
    },
    /// The person's hand: the receiver's load term [kg] and grip force [N] from now on.
    Command {
        /// Load term m_r [kg].
        load: Option<f64>,
        /// Grip force f_d [N].
        grip_force: Option<f64>,
    },
    /// Stop the clock.
    Pause,
    /// Go on from where it stopped.
    Resume,
    /// Jump to the receiver's contact t_0 (when before it).
    Skip,
    /// Send back the try so far as a recording and a scenario that replays it.
    Save,
}

/// Parses a client message; the error is the reply's text.
pub fn parse(text: &str) -> Result<ClientMessage, String> {
    if text.len() > MAX_MESSAGE_BYTES {
        return Err(format!(
            "a message of {} bytes: expected at most {MAX_MESSAGE_BYTES}",
            text.len()
        ));
    }
    serde_json::from_str(text).map_err(|e| {
        format!(
            "cannot read the message ({e}): expected a JSON object with \"type\" one of start, \
             command, pause, resume, skip, save"
        )
    })
}

/// A token bucket: [`MAX_MESSAGES_PER_SECOND`] messages a second, as many in a burst.
#[derive(Debug, Clone)]
pub struct RateLimit {
    tokens: f64,
    last: std::time::Instant,
    /// Whether the client has been told that it is over the limit (told once per burst).
    pub warned: bool,
}

impl RateLimit {
    /// A full bucket.
    pub fn new(now: std::time::Instant) -> Self {
        RateLimit {
            tokens: MAX_MESSAGES_PER_SECOND,
            last: now,
            warned: false,
        }
    }

    /// Takes a token at `now`; false when there is none.
    pub fn take(&mut self, now: std::time::Instant) -> bool {
        let dt = now.saturating_duration_since(self.last).as_secs_f64();
        self.last = now;
        self.tokens = (self.tokens + dt * MAX_MESSAGES_PER_SECOND).min(MAX_MESSAGES_PER_SECOND);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            self.warned = false;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn messages_parse_and_bad_ones_say_why() {
        assert_eq!(
            parse(r#"{"type":"command","load":0.05}"#),
            Ok(ClientMessage::Command {
                load: Some(0.05),
                grip_force: None
            })
        );
        assert_eq!(parse(r#"{"type":"pause"}"#), Ok(ClientMessage::Pause));
        for bad in [
            "",
            "null",
            "[1]",
            r#"{"type":"fly"}"#,
            r#"{"type":"command","load":"x"}"#,
            r#"{"type":"start","colour":"red"}"#,
            r#"{"type":"command","load":0.1,"grip":1}"#,
        ] {
            let e = parse(bad).expect_err(bad);
            assert!(e.contains("expected a JSON object"), "{bad}: {e}");
        }
        let long = format!(r#"{{"type":"save","x":"{}"}}"#, "a".repeat(5000));
        assert!(parse(&long).expect_err("long").contains("at most 4096"));
    }

    #[test]
    fn the_rate_limit_allows_a_burst_then_the_rate() {
        let t0 = Instant::now();
        let mut r = RateLimit::new(t0);
        let burst = (0..1000).take_while(|_| r.take(t0)).count();
        assert_eq!(burst, MAX_MESSAGES_PER_SECOND as usize);
        // Half a second later: half the rate's worth.
        let later = t0 + Duration::from_millis(500);
        let refill = (0..1000).take_while(|_| r.take(later)).count();
        assert_eq!(refill, (MAX_MESSAGES_PER_SECOND / 2.0) as usize);
    }
}
