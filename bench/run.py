"""armsync benchmark: two tables. Run: ``./dev python bench/run.py`` (nothing is asserted).

``--targets`` prints the first table only.

First the targets of issue 24 (the control step of a **running** controller, fed a
sampled run's measurements at the controller's rate and checked not to be in safe mode,
against one ``computeAllTerms`` of the follower; 6-DOF sampled and continuous runs;
realistic runs at several sensor delays in one process; the live UDP loop; the
controller's torques against the sampled run's for every velocity source), each measured
side by side in this one run; then the other rows: issue 14's (realistic and MuJoCo runs
against the ideal loop and a bare ``mj_step`` loop, the numpy + scipy baseline, a batch),
compile/load cost, wall times, the report page and the animation of the paper run.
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
from armsync.config import SOURCES  # noqa: E402
from armsync.errors import InputError  # noqa: E402
from armsync.live.controller import SyncController  # noqa: E402
from armsync.outputs.animate import animate, frame_count  # noqa: E402
from armsync.report import build_report  # noqa: E402

STEPS = 20_000
BATCH = 64


def measured_run(name: str | armsync.Scenario, t_end: float = 3.0
                 ) -> tuple[armsync.Scenario, armsync.Result]:
    """A sampled run of ``name`` over ``[0, t_end]``: the measurements a controller sees."""
    sc = armsync.load_scenario(name) if isinstance(name, str) else name
    sc = _replace(sc, mode="sampled", t_end=min(t_end, sc.simulation.t_end))
    res = armsync.simulate(sc)
    if res.status != "ok":
        raise RuntimeError(f"{sc.name}: the measured run stopped ({res.status})")
    return sc, res


def step_times(name: str | armsync.Scenario, safety: bool = True
               ) -> tuple[float, float, str, float]:
    """Median and p99 [us] of ``step()`` (or of the bare law) of a **running** controller.

    The controller is fed a sampled run's measurements ``(t_k, q_m, q, dq)`` in order, at
    the controller's rate (no stall, so no safe mode: checked after each pass), and its
    torque is compared with the run's. Returns ``(median, p99, backend, worst relative
    torque difference)``.
    """
    sc, res = measured_run(name)
    t, q_m, q, dq, tau = res.t, res["q_m"], res["q"], res["dq"], res["tau"]
    samples: list[int] = []
    worst = 0.0
    backend = ""
    while len(samples) < STEPS:
        ctrl = SyncController(sc)
        backend = ctrl.backend
        call = ctrl.step if safety else ctrl.law_step
        for k in range(len(t)):
            t0 = time.perf_counter_ns()
            out = call(float(t[k]), q_m[k], q[k], dq[k])
            samples.append(time.perf_counter_ns() - t0)
            worst = max(worst, float(np.max(np.abs(out - tau[k]))
                                     / max(float(np.max(np.abs(tau[k]))), 1e-300)))
        if ctrl.safe_mode_since is not None:  # the hold, not the laws, would be timed
            raise RuntimeError(f"{sc.name}: the timed controller entered safe mode at "
                               f"t = {ctrl.safe_mode_since} s ({ctrl.events})")
    arr = np.asarray(samples[len(t):] or samples) / 1e3  # the first pass warms up
    return float(np.median(arr)), float(np.percentile(arr, 99)), backend, worst


def terms_time(arm: object) -> float:
    """Median [us] of one ``pin.computeAllTerms`` of a Pinocchio arm, called from Python."""
    import pinocchio as pin

    model = arm.model  # type: ignore[attr-defined]
    data = model.createData()
    q, v = pin.neutral(model), np.full(model.nv, 0.1)
    out = np.empty(5000)
    for k in range(len(out)):
        t0 = time.perf_counter_ns()
        pin.computeAllTerms(model, data, q, v)
        out[k] = time.perf_counter_ns() - t0
    return float(np.median(out[500:])) / 1e3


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

    from armsync.engines.plants import planar2_mjcf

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
    """The rows of issue 24: (measurement, before, target, now), measured side by side."""
    rows = []
    for name, before, target in (("ur5-to-ur10", "16.5x", "<= 3x"),
                                 ("ur5-to-panda", "156x", "<= 4x"),
                                 ("so101-to-ur5", "203x", "<= 4x")):
        sc = armsync.load_scenario(name)
        med, p99, backend, worst = step_times(sc, True)
        terms = terms_time(sc.follower)
        rows.append((f"{name} step() of a running controller ({backend}) / one "
                     "computeAllTerms of the follower", before, target,
                     f"{med / terms:.1f}x ({med:.1f} us, p99 {p99:.1f} / {terms:.2f} us); "
                     f"torque vs run {worst:.1e}"))
    med, p99, backend, worst = step_times("paper", True)
    rows.append((f"paper two-link step() of a running controller ({backend})", "2.4 us",
                 "<= 2.5 us", f"{med:.2f} us (p99 {p99:.2f}); torque vs run {worst:.1e}"))
    ur10 = armsync.load_scenario("ur5-to-ur10")
    sampled = _replace(ur10, mode="sampled", t_end=30.0)
    armsync.simulate(_replace(sampled, t_end=0.01))  # warm
    t_samp = _once(lambda: armsync.simulate(sampled))
    rows.append(("ur5-to-ur10, 30 s at 1 kHz sampled, warm", "~18 s", "<= 1 s",
                 f"{t_samp:.2f} s"))
    warm = min(in_fresh_process("ur5-to-ur10", None) for _ in range(2))
    with tempfile.TemporaryDirectory() as cache:
        cold = in_fresh_process("ur5-to-ur10", cache)
    rows.append(("ur5-to-ur10 continuous, warm (second process) / cold compile",
                 "4.2 s / 15 s", "<= 1 s / <= 6 s", f"{warm:.2f} s / {cold:.2f} s"))
    real = _replace(armsync.load_scenario("paper-realistic"), t_end=2.0)
    times = []
    for delay in (0.001, 0.004, 0.009, 0.020):
        s = dataclasses.replace(real, sensors=dataclasses.replace(real.sensors, delay_s=delay))
        times.append(_once(lambda s=s: armsync.simulate(s)))
    rows.append(("paper-realistic 2 s at 4, 9, 20 ms sensor delay after one at 1 ms, "
                 "same process", "55-164 s each", "<= 2 s each, no recompile",
                 " / ".join(f"{t:.2f}" for t in times[1:]) + f" s (1 ms: {times[0]:.2f} s)"))
    rows.append(("so101-to-ur5 live over UDP, 60 s at 1 kHz", "not measured",
                 "p99 period <= 1.2 ms, < 0.1 % missed", live_udp("so101-to-ur5", 60.0)))
    worst_all: dict[str, float] = {}
    for name in ("paper", "ur5-to-ur10", "ur5-to-panda", "so101-to-ur5"):
        sc = _replace(armsync.load_scenario(name), mode="sampled")  # what a source needs
        for source in SOURCES:
            if source == "rodriguez-nijmeijer":  # refused: it needs the leader's torque
                continue
            try:
                s = dataclasses.replace(sc, follower_control=dataclasses.replace(
                    sc.follower_control, velocity_source=source))
                worst_all[f"{name}/{source}"] = torque_gap(s)
            except (ValueError, InputError, RuntimeError) as exc:
                worst_all[f"{name}/{source}"] = float("nan")
                print(f"  {name}/{source}: {exc}", file=sys.stderr)
    exact = [k for k, v in worst_all.items() if v <= 1e-9]
    off = ", ".join(f"{k} {v:.1e}" for k, v in worst_all.items() if not v <= 1e-9)
    rows.append(("SyncController vs a sampled run's torques, every source (rodriguez-"
                 "nijmeijer refused: it needs the leader's torque) x (paper, "
                 "ur5-to-ur10, ur5-to-panda, so101-to-ur5)", "exact for the virtual "
                 "manipulator only", "<= 1e-9 relative",
                 f"{len(exact)} of {len(worst_all)} pairs <= 1e-9" + (f"; off: {off}" if off
                                                                    else "")))
    return rows


def torque_gap(sc: armsync.Scenario, t_end: float = 1.0) -> float:
    """Worst relative difference of SyncController.command's torque and a sampled run's."""
    sc, res = measured_run(sc, t_end)
    ctrl = SyncController(sc)
    oracle = sc.follower_control.velocity_source == "oracle"  # it is given the true dx_m
    worst = 0.0
    for k in range(len(res.t)):
        out = ctrl.command(float(res.t[k]), res["q_m"][k], res["q"][k], res["dq"][k],
                           res["dx_m"][k] if oracle else None)
        ref = res["tau"][k]
        worst = max(worst, float(np.max(np.abs(out - ref)) / max(float(np.max(np.abs(ref))),
                                                                 1e-300)))
    return worst


def live_udp(name: str, duration: float) -> str:
    """p99 period and missed deadlines of the live UDP demo (``python -m armsync.live.udp``)."""
    cmd = [sys.executable, "-m", "armsync.live.udp", "--demo", "--scenario", name,
           "--duration", str(duration)]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    text = (done.stdout + done.stderr).strip().splitlines()
    keep = [line.strip() for line in text if "period" in line or "late" in line
            or "missed" in line]
    return f"rc {done.returncode}: " + "; ".join(keep[:4]) if keep else \
        f"rc {done.returncode}: {text[-1] if text else ''}"


def issue14_rows() -> list[tuple[str, str]]:
    """The rows of issue 14 (realistic and MuJoCo runs, the baseline, a batch), kept."""
    from armsync.config.hardware import PlantSettings

    rows = []
    paper = armsync.load_scenario("paper")
    sampled = _replace(paper, mode="sampled")
    t_samp = wall(lambda: armsync.simulate(sampled))
    real = armsync.load_scenario("paper-realistic")
    real_ode = dataclasses.replace(real, plant=PlantSettings())
    t_real = wall(lambda: armsync.simulate(real), repeats=2)
    t_real_ode = wall(lambda: armsync.simulate(real_ode))
    rows.append(("paper-realistic (MuJoCo plant) / paper --mode sampled",
                 f"{t_real / t_samp:.1f}x ({t_real:.2f} s / {t_samp:.3f} s)"))
    rows.append(("paper-realistic with the ODE plant / paper --mode sampled",
                 f"{t_real_ode / t_samp:.1f}x ({t_real_ode:.3f} s / {t_samp:.3f} s)"))
    muj = armsync.load_scenario("paper-mujoco")
    t_muj = wall(lambda: armsync.simulate(muj), repeats=2)
    t_bare = min(bare_mujoco_loop(muj) for _ in range(2))
    rows.append(("paper-mujoco / bare mj_step loop of the same steps",
                 f"{t_muj / t_bare:.2f}x ({t_muj:.2f} s / {t_bare:.2f} s)"))
    b_samp = _once(baseline_numpy.sampled)
    rows.append(("paper sampled vs the numpy + scipy baseline",
                 f"{b_samp / t_samp:.0f}x ({b_samp:.2f} s / {t_samp:.3f} s)"))
    workers = 2
    ks = list(np.linspace(0.5, 5.0, BATCH))
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(_variant, ks[:workers]))  # warm the workers (imports, compile cache)
        t0 = time.perf_counter()
        list(pool.map(_variant, ks))
        dt = time.perf_counter() - t0
    rows.append((f"{BATCH} sampled paper variants, {workers} processes",
                 f"{BATCH / dt:.1f} runs/s"))
    return rows


def main() -> None:
    goal = targets()  # first, in a fresh process: what a user's control process sees
    w = [max(len(r[i]) for r in goal) for i in range(4)]
    heads = ("target of issue 24", "before", "target", "now")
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
    rows: list[tuple[str, str]] = issue14_rows()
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
            med, p99, backend, _ = step_times(name, safety)
            rows.append((f"control step, {name} ({backend}), {what}: median / p99",
                         f"{med:.2f} / {p99:.2f} us"))
    adaptive = dataclasses.replace(  # the adaptive law (issue 16) on the paper's arms
        _replace(paper, mode="sampled"), follower_control=dataclasses.replace(
            paper.follower_control, law="adaptive"))
    med, p99, backend, _ = step_times(adaptive, True)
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
