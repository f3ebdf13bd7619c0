"""The cost of a Python policy per control step (a benchmark, not a test).

    python crates/handover-py/benchmarks/policy_cost.py [--period 1e-4] [--repeat 5]

Runs Fig. 1 with the built-in receiver, then with a Python receiver policy that returns no
command at every control instant from t_0 on (so the hand-over is the built-in's), and reports
the extra wall time per call: the Python call itself (GIL, the observation dict, the call,
reading the command) plus the integrator's step ending at the control instant.
"""

import argparse
import time

import handover


class Idle:
    def __init__(self, period):
        self.control_period = period
        self.calls = 0
        self.inside = 0.0

    def update(self, obs):
        t0 = time.perf_counter()
        self.calls += 1
        self.inside += time.perf_counter() - t0
        return None


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--period", type=float, default=1e-4)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    # A receiver that never takes the load: the policy's run and the built-in's both hold.
    scenario = handover.Scenario.preset("fig1").with_overrides({"giver.strategy": "hold"})
    base, _ = best(lambda: handover.Simulator(scenario, record_interval=None).result(), a.repeat)

    def with_policy():
        p = Idle(a.period)
        handover.Simulator(scenario, receiver=p, record_interval=None).result()
        return p

    wall, p = best(with_policy, a.repeat)
    per_call = (wall - base) / p.calls
    print(f"built-in run {base * 1e3:.1f} ms; with a Python policy every {a.period:g} s: "
          f"{wall * 1e3:.1f} ms, {p.calls} calls")
    print(f"per control step: {per_call * 1e6:.2f} us (Python call and the step ending there)")


if __name__ == "__main__":
    main()
