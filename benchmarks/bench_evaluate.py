"""How fast the twin scores a generation: ``evaluate`` against the physics alone and a Python loop.

For each model, the same population (15 random thesis gaits × 20 s, seed 0) is timed:

1. ``evaluate`` on all cores (one thread per core), the GA's path;
2. ``evaluate`` on one thread;
3. raw MuJoCo, single thread: ``mujoco.rollout.rollout`` of the same model from the same
   start with every step's control given in advance: MuJoCo's own stepping, no gaitbot code;
4. a plain Python loop, one ``MjData``, ``mj_step`` per step (what a newcomer writes).

Prints simulated steps per second and seconds per generation for each (medians of
``--repeat`` runs), and the ratios: evaluate per core / raw single thread (target ≥ 0.9:
gaitbot adds under 10 % to the physics) and evaluate on all cores / Python loop. The raw
rollout must also end every creature where ``evaluate`` does (checked, bit for bit).

    nice -n 10 .venv/bin/python benchmarks/bench_evaluate.py [--repeat 5] [--models thesis-1 ...]
    nice -n 10 .venv/bin/python benchmarks/bench_evaluate.py --robot calibration/thesis-1-sts3215.robot.toml

``--robot``: the robot file's model with its servos as measured (``bam-m1`` on every joint,
as ``gaitbot evolve --robot`` scores them: friction constraints included).

This machine's cores are shared with other work: numbers are noisy; read the medians.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import mujoco.rollout
import numpy as np

from gaitbot.twin import evaluate, load_model
from gaitbot.twin.build import angle_to_qpos_rad
from gaitbot.twin.evaluate import compiled_model, default_nthread
from gaitbot.twin.rollout import schedule

N_AGENTS = 15
DURATION_S = 20.0


def population(morph, seed: int = 0) -> np.ndarray:
    """15 random thesis gaits, (15, 8, n_joints) degrees."""
    rng = np.random.default_rng(seed)
    return 110.0 + 20.0 * rng.integers(0, 8, size=(N_AGENTS, 8, morph.n_joints))


def step_controls(model, angles_deg: np.ndarray) -> np.ndarray:
    """Every step's servo targets, (n, n_steps, nu) radians, from the evaluation's schedule."""
    targets = angle_to_qpos_rad(angles_deg)
    blocks = schedule(DURATION_S, 1.0 / 3.0, model.opt.timestep, angles_deg.shape[1])
    poses = np.concatenate([np.full(n, pose) for pose, n in blocks])
    return np.ascontiguousarray(targets[:, poses, :])


def start_state(model) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    return state


def time_raw(model, controls: np.ndarray) -> tuple[float, np.ndarray]:
    data = mujoco.MjData(model)
    init = np.tile(start_state(model), (controls.shape[0], 1))
    t0 = time.perf_counter()
    state, _ = mujoco.rollout.rollout(model, data, init, controls)
    elapsed = time.perf_counter() - t0
    qpos0 = 1 + 0  # FULLPHYSICS state: time, then qpos
    return elapsed, state[:, -1, qpos0:qpos0 + 3].copy()


def time_python_loop(model, controls: np.ndarray) -> float:
    data = mujoco.MjData(model)
    t0 = time.perf_counter()
    for agent in controls:
        mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_forward(model, data)
        for u in agent:
            data.ctrl[:] = u
            mujoco.mj_step(model, data)
    return time.perf_counter() - t0


def time_evaluate(morph, angles: np.ndarray, nthread: int, servo_params=None) -> tuple[float, np.ndarray]:
    t0 = time.perf_counter()
    res = evaluate(morph, angles, duration_s=DURATION_S, nthread=nthread, servo_params=servo_params)
    return time.perf_counter() - t0, res.final_pos_m


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--models", nargs="+", default=["thesis-1", "thesis-2", "thesis-3"])
    ap.add_argument("--python-loop-repeat", type=int, default=1,
                    help="repeats of the slow Python loop (default 1)")
    ap.add_argument("--robot", help="a robot file: its model, every joint its servo as measured (bam-m1)")
    args = ap.parse_args(argv)
    servo_params = None
    if args.robot:
        from gaitbot.robot import load_robot

        robot = load_robot(args.robot)
        args.models = [robot.model]
        servo_params = {js.joint: js.twin_servo() for js in robot.joints}
    cores = default_nthread()
    print(f"{N_AGENTS} agents x {DURATION_S:g} s per generation; {cores} cores; medians of {args.repeat} runs")
    for name in args.models:
        morph = load_model(name)
        model = compiled_model(morph, servo_params)
        angles = population(morph)
        controls = step_controls(model, angles)
        steps = controls.shape[0] * controls.shape[1]
        evaluate(morph, angles[:2], duration_s=0.5, servo_params=servo_params)  # warm up: model cache, threads
        t_all, t_one, t_raw = [], [], []
        same = True
        for _ in range(args.repeat):
            t, end_eval = time_evaluate(morph, angles, cores, servo_params)
            t_all.append(t)
            t, _ = time_evaluate(morph, angles, 1, servo_params)
            t_one.append(t)
            t, end_raw = time_raw(model, controls)
            t_raw.append(t)
            same &= bool(np.array_equal(end_eval, end_raw))
        t_py = [time_python_loop(model, controls) for _ in range(args.python_loop_repeat)]
        rows = [("evaluate, all cores", t_all), ("evaluate, 1 thread", t_one),
                ("raw MuJoCo rollout, 1 thread", t_raw), ("Python mj_step loop", t_py)]
        tag = f", servos as measured from {args.robot}" if servo_params else ""
        print(f"\n{name}{tag} ({morph.n_joints} joints, {model.opt.timestep * 1e3:.3f} ms steps, {steps} steps)")
        med = {}
        for label, ts in rows:
            m = med[label] = statistics.median(ts)
            print(f"  {label:30s} {steps / m:10.0f} steps/s {m:7.3f} s/generation")
        per_core = med["raw MuJoCo rollout, 1 thread"] / med["evaluate, 1 thread"]
        speedup = med["Python mj_step loop"] / med["evaluate, all cores"]
        print(f"  evaluate per core / raw single thread: {per_core:.3f}  (target >= 0.9)")
        print(f"  evaluate all cores / Python loop:      {speedup:.2f}x")
        print(f"  raw rollout ends where evaluate does: {'yes, bit for bit' if same else 'NO'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
