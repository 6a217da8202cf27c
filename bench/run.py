"""armsync benchmark: two tables. Run: ``./dev python bench/run.py`` (nothing is asserted).

``--targets`` prints the first table only.

First the targets of issue 14 (realistic and MuJoCo runs against the ideal loop and a bare
``mj_step`` loop, the paper run against the numpy + scipy baseline, control-step times,
a 6-DOF run in a second process, a batch of runs on the cores), each measured side by side
in this one run; then the other rows: compile/load cost, wall times, the report page and
the animation of the paper run.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import baseline_numpy  # noqa: E402

import armsync  # noqa: E402
from armsync.animate import animate, frame_count  # noqa: E402
from armsync.controller import SyncController  # noqa: E402
from armsync.engines.state import initial_state, split_sizes, state_sizes  # noqa: E402
from armsync.report import build_report  # noqa: E402

STEPS = 20_000
BATCH = 64


def step_times(name: str | armsync.Scenario, safety: bool = True) -> tuple[float, float, str]:
    """Median and p99 [us] of ``step()`` (with the safety layer) or of the bare law."""
    sc = armsync.load_scenario(name) if isinstance(name, str) else name
    ctrl = SyncController(sc)
    q_m, _, _, _, q, _ = split_sizes(initial_state(sc), *state_sizes(sc))
    dq = np.full(sc.follower.n, 0.01)
    call = ctrl.step if safety else ctrl.law_step
    for k in range(500):
        call(k * 1e-3, q_m, q, dq)
    samples = np.empty(STEPS)
    for k in range(STEPS):
        t0 = time.perf_counter_ns()
        call(1.0 + k * 1e-3, q_m, q, dq)
        samples[k] = time.perf_counter_ns() - t0
    return float(np.median(samples)) / 1e3, float(np.percentile(samples, 99)) / 1e3, ctrl.backend


def wall(fn, repeats: int = 3) -> float:  # type: ignore[no-untyped-def]
    return min(_once(fn) for _ in range(repeats))


def _once(fn) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _variant(k: float) -> float:
    sc = armsync.load_scenario("paper")
    sc = dataclasses.replace(sc, virtual=dataclasses.replace(sc.virtual, L1=k, L2=k),
                             simulation=dataclasses.replace(sc.simulation, mode="sampled"))
    return armsync.compute_metrics(armsync.simulate(sc))["errors"]["estimate"]["position"]["rms"]


def _replace(sc, **sim):  # type: ignore[no-untyped-def]
    return dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, **sim))


def bare_mujoco_loop(sc) -> float:  # type: ignore[no-untyped-def]
    """Seconds of the ``mj_step`` calls a MuJoCo run makes, and nothing else."""
    import mujoco

    from armsync.plants import planar2_mjcf

    hw = sc.plant
    models = [mujoco.MjModel.from_xml_string(planar2_mjcf(a, hw.timestep, hw.integrator))
              for a in (sc.leader, sc.follower)]
    datas = [mujoco.MjData(m) for m in models]
    nstep = max(1, round(sc.simulation.dt / hw.timestep))
    (mm, mf), (dm, df) = models, datas
    t0 = time.perf_counter()
    for _ in range(sc.simulation.n_samples - 1):
        mujoco.mj_step(mm, dm, nstep=nstep)
        mujoco.mj_step(mf, df, nstep=nstep)
    return time.perf_counter() - t0


def in_fresh_process(name: str, cache: str | None) -> float:
    """``simulate()`` wall time of ``name`` in a new process (``cache``: a numba cache dir)."""
    code = (f"import time, armsync; sc = armsync.load_scenario({name!r}); "
            "t = time.perf_counter(); armsync.simulate(sc); print(time.perf_counter() - t)")
    env = dict(os.environ)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                         capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])


def targets() -> list[tuple[str, str, str, str]]:
    """The rows of issue 14: (measurement, before, target, now), measured side by side."""
    from armsync.hardware import PlantSettings

    rows = []
    for name, before, target in (("paper", "2.49 us", "<= 2.5 us"),
                                 ("ur5-to-ur10", "19.5 us", "<= 10 us")):
        med, p99, backend = step_times(name, True)  # first: before the heavy runs below
        rows.append((f"{name} SyncController.step() median ({backend})", before, target,
                     f"{med:.2f} us (p99 {p99:.2f})"))
    paper = armsync.load_scenario("paper")
    sampled = _replace(paper, mode="sampled")
    t_samp = wall(lambda: armsync.simulate(sampled))
    real = armsync.load_scenario("paper-realistic")
    real_ode = dataclasses.replace(real, plant=PlantSettings())
    t_real = wall(lambda: armsync.simulate(real), repeats=2)
    t_real_ode = wall(lambda: armsync.simulate(real_ode))
    rows.append(("paper-realistic (MuJoCo plant) / paper --mode sampled", "154x", "<= 3x",
                 f"{t_real / t_samp:.1f}x ({t_real:.2f} s / {t_samp:.3f} s)"))
    rows.append(("paper-realistic with the ODE plant / paper --mode sampled", "-", "<= 3x",
                 f"{t_real_ode / t_samp:.1f}x ({t_real_ode:.3f} s / {t_samp:.3f} s)"))
    muj = armsync.load_scenario("paper-mujoco")
    t_muj = wall(lambda: armsync.simulate(muj), repeats=2)
    t_bare = min(bare_mujoco_loop(muj) for _ in range(2))
    rows.append(("paper-mujoco / bare mj_step loop of the same steps", "8.2x", "<= 2x",
                 f"{t_muj / t_bare:.2f}x ({t_muj:.2f} s / {t_bare:.2f} s)"))
    b_samp = _once(baseline_numpy.sampled)
    rows.append(("paper sampled vs the numpy + scipy baseline", "229x", ">= 200x",
                 f"{b_samp / t_samp:.0f}x ({b_samp:.2f} s / {t_samp:.3f} s)"))
    warm = min(in_fresh_process("ur5-to-ur10", None) for _ in range(2))
    with tempfile.TemporaryDirectory() as cache:
        cold = in_fresh_process("ur5-to-ur10", cache)
    rows.append(("ur5-to-ur10 simulate(), second process / cold cache", "1.7 s / 13 s",
                 "<= 2 s / <= 6 s", f"{warm:.2f} s / {cold:.2f} s"))
    workers = 2
    ks = list(np.linspace(0.5, 5.0, BATCH))
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(_variant, ks[:workers]))  # warm the workers (imports, compile cache)
        t0 = time.perf_counter()
        list(pool.map(_variant, ks))
        dt = time.perf_counter() - t0
    rows.append((f"{BATCH} sampled paper variants, {workers} processes", "28 runs/s",
                 ">= 40 runs/s", f"{BATCH / dt:.1f} runs/s"))
    return rows


def main() -> None:
    goal = targets()  # first, in a fresh process: what a user's control process sees
    w = [max(len(r[i]) for r in goal) for i in range(4)]
    heads = ("target of issue 14", "before", "target", "now")
    print("  ".join(f"{h:{w[i]}s}" for i, h in enumerate(heads)))
    print("-" * (sum(w) + 6))
    for r in goal:
        print("  ".join(f"{c:{w[i]}s}" for i, c in enumerate(r)))
    print(flush=True)
    if "--targets" in sys.argv:
        return
    paper = armsync.load_scenario("paper")
    sampled = dataclasses.replace(paper, simulation=dataclasses.replace(paper.simulation,
                                                                        mode="sampled"))
    t0 = time.perf_counter()
    armsync.simulate(dataclasses.replace(sampled, simulation=dataclasses.replace(
        sampled.simulation, t_end=0.01)))
    armsync.simulate(dataclasses.replace(paper, simulation=dataclasses.replace(
        paper.simulation, t_end=0.01)))
    first = time.perf_counter() - t0
    rows: list[tuple[str, str]] = []
    with tempfile.TemporaryDirectory() as cache:  # a cold numba cache: the real compile cost
        code = ("import time, dataclasses, armsync; t = time.perf_counter(); "
                "sc = armsync.load_scenario('paper'); "
                "s = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, "
                "t_end=0.01)); armsync.simulate(s); armsync.simulate(dataclasses.replace(s, "
                "simulation=dataclasses.replace(s.simulation, mode='sampled'))); "
                "print(time.perf_counter() - t)")
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        cold = float(subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                    capture_output=True, text=True).stdout.strip())
    rows.append(("one-time compile, cold numba cache (two-link kernels)", f"{cold:.2f} s"))
    for name in ("paper", "ur5-to-ur10", "ur5-to-panda", "so101-to-ur5"):  # n != m: numpy
        for safety, what in ((True, "step() with safety layer"), (False, "bare law")):
            med, p99, backend = step_times(name, safety)
            rows.append((f"control step, {name} ({backend}), {what}: median / p99",
                         f"{med:.2f} / {p99:.2f} us"))
    adaptive = dataclasses.replace(  # the adaptive law (issue 16) on the paper's arms
        _replace(paper, mode="sampled"), follower_control=dataclasses.replace(
            paper.follower_control, law="adaptive"))
    med, p99, backend = step_times(adaptive, True)
    rows.append((f"control step, paper, law = adaptive ({backend}), step(): median / p99",
                 f"{med:.2f} / {p99:.2f} us"))
    rows.append(("first simulate() in a process, warm cache (load)", f"{first:.2f} s"))
    t_cont = wall(lambda: armsync.simulate(paper))
    t_samp = wall(lambda: armsync.simulate(sampled))
    rows.append(("paper, continuous (Radau 1e-10), armsync", f"{t_cont:.3f} s"))
    rows.append(("paper, 1 kHz sampled, armsync", f"{t_samp:.3f} s"))
    b_cont = _once(baseline_numpy.continuous)
    b_samp = _once(baseline_numpy.sampled)
    rows.append(("paper, continuous, numpy+scipy baseline", f"{b_cont:.2f} s"))
    rows.append(("paper, 1 kHz sampled, numpy+scipy baseline", f"{b_samp:.2f} s"))
    rows.append(("speed-up continuous / sampled",
                 f"{b_cont / t_cont:.0f}x / {b_samp / t_samp:.0f}x"))
    _, ref = baseline_numpy.sampled()
    res = armsync.simulate(sampled)
    gap = float(np.max(np.abs(ref[:, 8:10] - res["q"])))
    rows.append(("baseline vs armsync, sampled follower q (max abs diff)", f"{gap:.1e} rad"))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "paper"
        res_full = armsync.simulate(armsync.load_scenario("paper"))
        armsync.save_result(res_full, out)
        t_rep = wall(lambda: build_report(out), repeats=2)
        size = (out / "report.html").stat().st_size / 1e6
        rows.append((f"armsync report of the paper run ({size:.1f} MB page)", f"{t_rep:.2f} s"))
        n = frame_count(out, fps=25, speed=2)
        t_gif = _once(lambda: animate(out, fps=25, speed=2, mp4=False))
        t_both = _once(lambda: animate(out, fps=25, speed=2))
        rows.append((f"armsync animate, paper, {n} frames: GIF / GIF + MP4",
                     f"{t_gif:.2f} s / {t_both:.2f} s"))
    width = max(len(r[0]) for r in rows)
    print(f"{'measurement':{width}s}  value")
    print("-" * (width + 20))
    for label, value in rows:
        print(f"{label:{width}s}  {value}")
    print(f"\n(median of {STEPS} steps; walls are the best of 3 after warm-up; "
          f"machine: {os.cpu_count()} cores, python {sys.version.split()[0]})")


if __name__ == "__main__":
    main()
