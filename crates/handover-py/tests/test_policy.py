"""Algorithm 2 written as a Python receiver policy reproduces the built-in receiver's Fig. 1."""

import handover


class Algorithm2:
    """The paper's robotic receiver: from t_start a load ramp at mu_r with
    f_d = eps_r m_r + f_init; on the haptic cue (both fingertips rising faster than 9 mm/s) its
    own estimator from m_hat(t_b) = m_r(t_b), with f_d = eps_r m_hat. Called at t_0, at
    t_start, every 1 us while loading (watching for the cue), and no more once estimating."""

    control_period = 1e-3

    def __init__(self, transfer_start=6.5, load_rate=0.16, initial_grip=0.5, grip_slope=50.0,
                 cue_threshold=0.009, loading_period=1e-6):
        self.t_start, self.rate, self.f_init = transfer_start, load_rate, initial_grip
        self.slope, self.threshold, self.h = grip_slope, cue_threshold, loading_period
        self.phase = "touching"
        self.calls = 0

    def update(self, obs):
        self.calls += 1
        t = obs["time"]
        if self.phase == "touching":
            if t < self.t_start:
                return {"next_update": self.t_start}
            self.phase = "loading"
            return {"load_rate": self.rate, "grip_slope": self.slope,
                    "grip_offset": self.f_init, "phase": "loading",
                    "next_update": t + self.h}
        if self.phase == "loading":
            (_, vy3), (_, vy4) = obs["tip_velocities"]
            if min(vy3, vy4) > self.threshold:
                self.phase = "estimating"
                return {"estimator": "start", "grip_slope": self.slope, "grip_offset": 0.0,
                        "phase": "estimating", "next_update": float("inf")}
            return {"next_update": t + self.h}
        return None


def test_algorithm_2_in_python_reproduces_fig1():
    scenario = handover.Scenario.preset("fig1")
    built_in = handover.run(scenario).summary
    policy = Algorithm2()
    sim = handover.Simulator(scenario, receiver=policy)
    result = sim.result()
    s = result.summary
    assert result.outcome == built_in["outcome"] == "handed_over"
    assert abs(s["giver_release_time"] - built_in["giver_release_time"]) < 1e-6
    assert abs(s["receiver_cue_time"] - built_in["receiver_cue_time"]) < 1e-6
    # The sampled cue is seen at the first control instant after the located one.
    assert s["receiver_cue_time"] >= built_in["receiver_cue_time"]
    # The rest of the run follows the built-in's, shifted by the cue's lag (under 1 us).
    assert abs(s["settle_time"] - built_in["settle_time"]) < 1e-5
    assert sim.state["receiver_policy_calls"] == policy.calls
    print(f"release {s['giver_release_time']:.9f} vs {built_in['giver_release_time']:.9f}; "
          f"cue {s['receiver_cue_time']:.9f} vs {built_in['receiver_cue_time']:.9f}; "
          f"{policy.calls} calls")


class Algorithm1:
    """The paper's giver (receiver-initiated): from t_start f_d = eps_g m_hat + f_end, open when
    its mass estimate m_hat falls below zero, checked every `period` seconds."""

    def __init__(self, period, transfer_start=6.5, grip_slope=50.0, final_grip=0.5):
        self.control_period = period
        self.t_start, self.slope, self.f_end = transfer_start, grip_slope, final_grip
        self.following = False

    def update(self, obs):
        if not self.following:
            if obs["time"] < self.t_start:
                return {"next_update": self.t_start}
            self.following = True
            return {"grip_slope": self.slope, "grip_offset": self.f_end, "phase": "following"}
        if obs["mass_estimate"] is not None and obs["mass_estimate"] < 0.0:
            return {"open": True}
        return None


def test_algorithm_1_as_a_python_giver_releases_within_its_period():
    scenario = handover.Scenario.preset("fig1")
    built_in = handover.run(scenario, record_interval=None).summary
    for period in (1e-3, 1e-4):
        s = handover.Simulator(scenario, giver=Algorithm1(period), record_interval=None
                               ).result().summary
        assert s["outcome"] == "handed_over"
        lag = s["giver_release_time"] - built_in["giver_release_time"]
        # Sampled: it opens at the first control instant after m_hat crossed zero.
        assert 0.0 <= lag < period, (period, lag)
        assert s["transfer_start_time"] == built_in["transfer_start_time"]


def test_a_giver_that_never_opens_keeps_the_object():
    scenario = handover.Scenario.preset("fig1")
    held = handover.run(scenario.with_overrides({"giver.strategy": "hold"})).summary
    s = handover.Simulator(scenario, giver=lambda obs: None).result().summary
    assert s["outcome"] == held["outcome"] == "giver_kept"
    assert s["giver_release_time"] is None
