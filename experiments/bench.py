"""Synthesis throughput benchmark.

    python -m experiments.bench                  # default case, all rows (takes a while)
    python -m experiments.bench --quick          # reduced smoke run
    python -m experiments.bench --json out.json  # also write the figures as JSON

Default case: robot III (6-RRRS), nominal tilt 30 deg, the full reference trajectory (Ts =
0.01 s), 100 particles, PSO, float64, every fitness stage.  ``compile_s`` is the wall time of
generation 0 (compilation included); ``generation_s`` the median of further generations
(ask + batched fitness + tell, one jitted call each); ``run_s`` the sum of 30 generations of
the same swarm (a paper run of 100 x 30 without its compilation), with the mean and the last
generation's time (a converging swarm sends more designs to the trajectory stages).
``first_generation_s`` is what a user waits for on a new design space: from ``Problem(...)``
of a 6-RUS space to the end of generation 1 (tracing and compiling both programs, no cache).  ``peak_rss_mb`` is the peak resident
memory of the whole process; every row after the main one starts with JAX's caches cleared
(``jax.clear_caches``), so it is the largest single case's peak, not the sum of all programs.
"""
from __future__ import annotations

import argparse
import gc
import json
import platform
import resource
import statistics
import sys
import time

import numpy as np

from pkmjax.optim.config import OptimiserConfig
from pkmjax.synthesis.checks import dynamic_stage, kinematic_checks
from pkmjax.synthesis.settings import default_limits
from pkmjax.synthesis.swarm import swarm_corners, swarm_legs
from pkmjax.synthesis.types import FitnessSettings
from pkmjax.task.tasks import make_task

# a paper run: 30 generations of 100 particles (the main row's case)
RUN_GENERATIONS = 30


def _peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def time_generations(robot, tilt, ts, particles, n_gen, seed=0, method="pso", devices=None,
                     xla_fusion=False, trajectory_chunk=None, scan_chunk=None,
                     scan_chunk_wide=None, sections="fixed", free_rotation=None):
    """(compile_s, median generation_s, n_samples, fitness, task, state, times) of a PSO on
    one robot, ``times`` the wall time of each of the ``n_gen`` generations (``devices``:
    shard the swarm over that many devices, ``xla_fusion``: see OptimiserConfig;
    ``trajectory_chunk``, ``scan_chunk``, ``scan_chunk_wide``: see FitnessSettings;
    ``sections``: the cross-section design mode of experiments.tilt_sweep, one tube class;
    ``free_rotation``: a criterion of pkmjax.task.redundancy, the tool rotation moved per
    design, or None)."""
    import jax

    from pkmjax.optim import optimise
    from pkmjax.paper.sweep import design_space
    from pkmjax.synthesis import fitness as F
    task = make_task(tilt, ts=ts)
    sec = None if sections == "fixed" else dict(mode=sections, classes="single",
                                                 objective="energy")
    space = design_space(robot, dict(scenario="paper", sections=sec))
    from pkmjax.task.redundancy import RedundancySettings
    free = None if free_rotation is None else RedundancySettings(free_rotation)
    fit = F.make_fitness(space, settings=FitnessSettings(trajectory_chunk=trajectory_chunk,
                                                         scan_chunk=scan_chunk,
                                                         scan_chunk_wide=scan_chunk_wide,
                                                         free_rotation=free))
    cfg = OptimiserConfig(method=method, population_size=particles, generations=n_gen,
                          seed=seed, devices=devices, xla_fusion=xla_fusion)
    init = optimise.make_init(fit, cfg, fit.n_dims, (task,))
    step = optimise.make_generation_step(fit, cfg, fit.n_dims, (task,))
    t0 = time.perf_counter()
    state, rec = init()
    jax.block_until_ready(state)
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(n_gen):
        t0 = time.perf_counter()
        state, rec = step(state)
        jax.block_until_ready(state)
        times.append(time.perf_counter() - t0)
    stages = np.bincount(np.asarray(rec.aux.stage), minlength=11)
    print(f"  last generation: {int(stages[1:5].sum())} of {particles} designs failed stages 1-4 "
          f"(trajectory stages skipped), stage counts 0..10: {stages.tolist()}",
          file=sys.stderr, flush=True)
    return compile_s, statistics.median(times), int(task.n_samples), fit, task, state, times


def first_generation(tilt, ts, particles, devices="auto"):
    """Wall time (s) of a user's first run on a design space not compiled before: from
    ``Problem(...)`` of a 6-RUS space (the README's example; no program of it in memory and
    no persistent cache) until generation 1 is done (generation 0 and one step, both
    programs compiled)."""
    import jax

    import pkmjax as pk
    t0 = time.perf_counter()
    space = pk.DesignSpace.create("RUS", base="G1", platform="P1", reference_length=0.52,
                                  world_pos=(0.65, 0.35, -0.514))
    problem = pk.Problem(space, make_task(tilt, ts=ts), objectives="energy")
    result = problem.run(OptimiserConfig(population_size=particles, generations=1, seed=0,
                                         devices=devices))
    jax.block_until_ready(result.best_x)
    return time.perf_counter() - t0


def time_stages(fit, task, U, repeats=2):
    """Wall time of each fitness stage on the swarm U (P, n), compiled separately, by the code
    paths the fitness runs: the corner IK (stages 1-4, :func:`pkmjax.synthesis.fitness.swarm_corners`)
    on every design; the trajectory stages on the designs that pass stages 1-4 (on all
    designs if none does), as one batch: trajectory IK = the scan on their legs as one axis
    plus the leg-major solution pass, then the kinematic checks, then dynamics + cut wrenches
    + stress (:mod:`pkmjax.dynamics.legwise`).  The fitness runs the trajectory stages in chunks
    (``scan_chunk_size``, ``trajectory_chunk_size``)."""
    import jax
    import jax.numpy as jnp

    from pkmjax.backend.compile import jit
    from pkmjax.dynamics import legwise
    from pkmjax.kinematics.ik_trajectory import trajectory_scan_legs
    from pkmjax.math import soa as S
    from pkmjax.model import mass
    from pkmjax.synthesis import fitness as F
    spec, sc, st = fit.space, fit.scenario, fit.settings
    lim = default_limits()
    keys = jax.vmap(lambda u: F.design_key(u, st.seed))(U)  # the fitness's keys
    section = mass.tube_section(sc.mass_model)

    def build(U):
        phys = jax.vmap(spec.physical)(U)
        return jax.vmap(spec.robot)(phys), phys

    def corners(U):
        robots, ph = build(U)
        return swarm_corners(robots, task, lim, st, keys, ph["r_base"], ph["r_plf"])

    def traj(U, q0):
        robots = build(U)[0]
        m, n = robots.n_legs, robots.n_joints
        q_t, _ = trajectory_scan_legs(swarm_legs(robots, st.traj_ik), task,
                                      S.from_last(q0.reshape(-1, n)), st.traj_ik,
                                      lim.traj_fail_tol, group=m)
        q_t = jnp.moveaxis(S.to_last(q_t).reshape(-1, U.shape[0], m, n), 1, 0)
        return jax.vmap(lambda r, q: legwise.trajectory_solution_legwise(
            r, task.x, task.xd, task.xdd, S.from_last(q), lim.traj_fail_tol))(robots, q_t)

    def kin(U, sol):
        return jax.vmap(lambda r, s: kinematic_checks(
            r, task, lim, legwise.joint_trajectory(s.q), legwise.joint_trajectory(s.qd),
            s.first_failure))(build(U)[0], sol)

    def dyn(U, sol):
        def one(r, s):
            out = legwise.trajectory_dynamics_legwise(r, task.x, task.xd, task.xdd, s, section)
            return dynamic_stage(r, task, sc.mass_model.yield_strength, *out)
        return jax.vmap(one)(build(U)[0], sol)

    out = {}

    def run(name, f, *args):
        c = jit(f).lower(*args).compile()
        res = c(*args)
        jax.block_until_ready(res)
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = c(*args)
            jax.block_until_ready(res)
            best = min(best, time.perf_counter() - t0)
        out[name] = best
        return res

    cs = run("corner_ik", corners, U)
    alive = np.asarray(~(cs.flags[0] | cs.flags[1] | cs.flags[2] | cs.flags[3]))
    idx = np.nonzero(alive)[0]
    if idx.size:
        print(f"  stages: {idx.size} of {U.shape[0]} designs pass stages 1-4 and reach the "
              "trajectory stages", file=sys.stderr, flush=True)
    else:
        idx = np.arange(U.shape[0])
        print("  stages: no design passes stages 1-4; the trajectory stages are timed on all "
              "of them", file=sys.stderr, flush=True)
    Ua, q0 = U[idx], cs.q[idx, 0]
    sol = run("trajectory_ik", traj, Ua, q0)
    run("kinematic_checks", kin, Ua, sol)
    run("dynamics_cut_wrenches_stress", dyn, Ua, sol)
    return out


def baseline_one_at_a_time(fit, task, U):
    """The same designs evaluated one at a time (batch of one in a Python loop)."""
    import jax

    from pkmjax.backend.compile import jit
    f = jit(fit)
    jax.block_until_ready(f(U[:1], task))
    t0 = time.perf_counter()
    for i in range(U.shape[0]):
        jax.block_until_ready(f(U[i:i + 1], task))
    return time.perf_counter() - t0


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="reduced smoke run")
    p.add_argument("--json", default=None, help="write the figures to this JSON file")
    p.add_argument("--markdown", default=None,
                   help="write the figures as a markdown table (host, commit, date) to this file")
    p.add_argument("--robot", default="III")
    p.add_argument("--tilt", type=float, default=30.0)
    p.add_argument("--particles", type=int, default=None)
    p.add_argument("--ts", type=float, default=None)
    p.add_argument("--generations", type=int, default=None, help="timed generations (>= 5)")
    p.add_argument("--scale-particles", nargs="*", type=int, default=None,
                   help="swarm sizes of the scaling rows (default 25 50 100 200 400)")
    p.add_argument("--scale-ts", nargs="*", type=float, default=None,
                   help="sample times of the scaling rows (default 0.04 0.02 0.01)")
    p.add_argument("--devices", type=int, default=None,
                   help="shard the swarm over this many devices (main row only; 1: no "
                        "sharding); default: one CPU device per core, as the other "
                        "command-line tools (pkmjax.backend.compile.use_cpu_cores)")
    p.add_argument("--xla-fusion", choices=("on", "off"), default="off",
                   help="compile the generation step with XLA's fusion pass (default off, as "
                        "OptimiserConfig.xla_fusion)")
    p.add_argument("--trajectory-chunk", type=int, default=None,
                   help="designs per batched call of the vectorised trajectory stages "
                        "(default: FitnessSettings' choice, 1 on the CPU)")
    p.add_argument("--scan-chunk", type=int, default=None,
                   help="designs per batched call of the trajectory IK scan (default: "
                        "FitnessSettings' choice, ceil(P / 6) on the CPU)")
    p.add_argument("--scan-chunk-wide", type=int, default=None,
                   help="designs per wide call of the trajectory IK scan (default: "
                        "FitnessSettings' choice, 2 scan chunks up to 68 designs on the CPU; "
                        "1 turns wide calls off)")
    p.add_argument("--sections", choices=("fixed", "nested", "joint"), default="fixed",
                   help="cross-section design of the main row (pkmjax.sections.tubes, one tube "
                        "class); the other rows, which time the fixed tubes, are skipped")
    p.add_argument("--free-rotation", default=None, metavar="CRITERION",
                   help="the main row with the tool rotation moved per design in the null "
                        "space for this criterion (pkmjax.synthesis.free_rotation: condition, "
                        "joint_range); the other rows are skipped")
    p.add_argument("--skip", nargs="*", default=[],
                   help="rows to skip: run stages first_generation robots scaling_particles "
                        "scaling_samples baseline")
    p.add_argument("--device", choices=("cpu", "gpu"), default="cpu",
                   help="gpu: the main row and its stages on the first GPU (JAX_PLATFORMS="
                        "cuda, no CPU devices forced; the other rows are skipped); an error "
                        "where none is present")
    a = p.parse_args(argv)
    if a.device == "gpu":
        a.skip = sorted(set(a.skip) | {"robots", "scaling_particles", "scaling_samples",
                                       "baseline"})
    if a.sections != "fixed" or a.free_rotation is not None:
        # the stage breakdown and the other rows time the fixed tubes on the shared task
        a.skip = sorted(set(a.skip) | {"stages", "robots", "scaling_particles",
                                       "scaling_samples", "baseline"}
                        | ({"first_generation"} if a.free_rotation is not None else set()))
    import os

    import pkmjax
    from pkmjax.backend.compile import use_cpu_cores
    if a.device == "gpu":
        os.environ["JAX_PLATFORMS"] = "cuda"  # before JAX starts a backend
        a.devices = a.devices or 1
    else:
        pkmjax.backend.compile.cap_cpu_isa()  # before the first computation: XLA reads XLA_FLAGS
        if a.devices is None:  # the default path: one CPU device per core, sharded ("auto")
            use_cpu_cores()
        elif a.devices > 1 and "device_count" not in os.environ.get("XLA_FLAGS", ""):
            os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_"
                                       f"platform_device_count={a.devices}").strip()
    import jax
    pkmjax.backend.precision.apply_default()  # float64 unless PKMJAX_PRECISION=float32
    if a.device == "gpu":
        try:
            jax.devices("gpu")
        except RuntimeError as e:
            raise SystemExit(f"bench --device gpu: no GPU is visible to JAX ({e}); install "
                             "jax[cuda12] on a machine with an NVIDIA GPU") from None
    import jax.numpy as jnp

    from pkmjax.backend.compile import compiler_options

    quick = a.quick
    P = a.particles or (8 if quick else 100)
    ts = a.ts or (0.04 if quick else 0.01)
    G = a.generations or (5 if quick else 6)
    scale_P = a.scale_particles or ([4, 8] if quick else [25, 50, 100, 200, 400])
    scale_ts = a.scale_ts or ([0.08, 0.04] if quick else [0.04, 0.02, 0.01])
    others = [] if quick else [r for r in ("I", "II", "III", "IV") if r != a.robot]
    say = lambda *m: print(*m, file=sys.stderr, flush=True)

    say(f"bench: robot {a.robot}, tilt {a.tilt}, Ts {ts}, {P} particles, {G} timed generations, "
        f"{a.sections} cross-sections, free tool rotation {a.free_rotation or 'off'}")
    fusion = a.xla_fusion == "on"
    opts = dict(xla_fusion=fusion, trajectory_chunk=a.trajectory_chunk, scan_chunk=a.scan_chunk,
                scan_chunk_wide=a.scan_chunk_wide)
    # the main row's swarm goes on for a whole paper run (the run row): generation_s is the
    # median of its first G generations, run_s the sum of all RUN_GENERATIONS
    n_run = 0 if (quick or "run" in a.skip) else RUN_GENERATIONS
    compile_s, _, n_samples, fit, task, state, times = time_generations(
        a.robot, a.tilt, ts, P, max(G, n_run), devices=a.devices or "auto",
        sections=a.sections, free_rotation=a.free_rotation, **opts)
    gen_s = statistics.median(times[:G])
    say(f"  compile_s {compile_s:.1f}  generation_s {gen_s:.3f}  samples {n_samples}")
    run = {}
    if n_run:
        run = dict(run_s=sum(times[:n_run]), mean_generation_s=statistics.mean(times[:n_run]),
                   last_generation_s=times[n_run - 1], generations=n_run)
        say(f"  run: {run}")
    from pkmjax.backend.sharding import resolve_devices
    from pkmjax.synthesis.swarm import scan_chunk_size, scan_chunk_wide_size, trajectory_chunk_size
    fusion_on = fusion or not compiler_options()
    chunk = trajectory_chunk_size(P, fit.settings)
    scan_chunk = scan_chunk_size(P, fit.settings)
    scan_wide = scan_chunk_wide_size(P, fit.settings)
    res = dict(device=f"{jax.devices()[0].device_kind} ({platform.processor() or platform.machine()}, "
                      f"{jax.local_device_count()} device(s), swarm sharded over "
                      f"{resolve_devices(a.devices or 'auto') or 1}, generation step "
                      f"compiled with XLA fusion "
                      f"{'on' if fusion_on else 'off'}, scan chunk {scan_chunk} (wide {scan_wide}), "
                      f"trajectory chunk {chunk})",
               sections=a.sections, free_rotation=a.free_rotation,
               dtype=str(jnp.zeros(()).dtype), n_particles=P, n_samples=n_samples,
               compile_s=compile_s, generation_s=gen_s, evals_per_s=P / gen_s, run=run)
    U = jax.random.uniform(jax.random.PRNGKey(1), (P, fit.n_dims))
    # the stage breakdown uses the current swarm (a realistic mix of stages)
    es = state.es_state
    U = getattr(es, "population", getattr(es, "position", U))
    res["stages"] = {} if "stages" in a.skip else time_stages(fit, task, U)
    say(f"  stages {res['stages']}")
    res["robots"] = {a.robot: gen_s}
    res["first_generation_s"] = None
    if "first_generation" not in a.skip:
        jax.clear_caches()
        gc.collect()
        res["first_generation_s"] = first_generation(a.tilt, ts, P, a.devices or "auto")
        say(f"  first generation of a new design space (6-RUS): {res['first_generation_s']:.1f} s")

    def row(*args):
        # each further row is its own case: drop the compiled programs of the earlier ones
        # (JAX keeps every executable alive otherwise, and peak_rss_mb would measure how
        # many rows ran rather than what one case needs)
        jax.clear_caches()
        gc.collect()
        return time_generations(*args, **opts)

    if "robots" not in a.skip:
        for r in others:
            res["robots"][r] = row(r, a.tilt, ts, P, G)[1]
            say(f"  robot {r}: {res['robots'][r]:.3f} s")
    res["scaling_particles"] = {}
    if "scaling_particles" not in a.skip:
        for n in scale_P:
            res["scaling_particles"][n] = gen_s if n == P else row(a.robot, a.tilt, ts, n, G)[1]
            say(f"  particles {n}: {res['scaling_particles'][n]:.3f} s")
    res["scaling_samples"] = {}
    if "scaling_samples" not in a.skip:
        for t in scale_ts:
            if t == ts:
                res["scaling_samples"][n_samples] = gen_s
            else:
                c, g, ns, *_ = row(a.robot, a.tilt, t, P, G)
                res["scaling_samples"][ns] = g
            say(f"  Ts {t}: {list(res['scaling_samples'].values())[-1]:.3f} s")
    res["baseline_one_at_a_time_s"] = (None if "baseline" in a.skip
                                       else baseline_one_at_a_time(fit, task, np.asarray(U)))
    say(f"  baseline one at a time: {res['baseline_one_at_a_time_s']}")
    res["peak_rss_mb"] = _peak_rss_mb()
    keys = ["device", "sections", "free_rotation", "dtype", "n_particles", "n_samples",
            "compile_s",
            "first_generation_s", "generation_s", "evals_per_s",
            "run", "peak_rss_mb", "stages", "robots", "scaling_particles", "scaling_samples",
            "baseline_one_at_a_time_s"]
    res = {k: res[k] for k in keys}
    text = json.dumps(res, indent=1)
    print(text)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text)
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(markdown(res, a))
    return 0


def host_description() -> str:
    """CPU model, cores and memory of this host (Linux), for the figures' header."""
    import os
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
        with open("/proc/cpuinfo") as f:
            flags = next((ln for ln in f if ln.startswith("flags")), "")
        isa = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
    except OSError:
        isa = "?"
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return f"{model}, {os.cpu_count()} cores, {mem:.0f} GiB, {isa}"


def markdown(res: dict, a) -> str:
    """The figures as a markdown table with host, commit and date."""
    import datetime
    import subprocess

    import jax
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        commit += " (+ uncommitted changes)" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "?"
    lines = [f"Host: {host_description()}; jax {jax.__version__}, {res['dtype']}; commit "
             f"{commit}; {datetime.date.today().isoformat()}.",
             f"Case: robot {a.robot}, tilt {a.tilt:g}, {res['n_samples']} samples, "
             f"{res['n_particles']} particles; {res['device']}.", "",
             "| figure | value |", "|---|---|",
             f"| generation_s (median) | {res['generation_s']:.3f} s |",
             f"| compile_s (generation 0) | {res['compile_s']:.1f} s |",
             f"| first_generation_s (new 6-RUS space, Problem to generation 1) | "
             f"{res['first_generation_s'] or float('nan'):.1f} s |",
             f"| evaluations per second | {res['evals_per_s']:.1f} |",
             f"| peak_rss_mb | {res['peak_rss_mb']:.0f} |"]
    if res.get("run"):
        r = res["run"]
        lines += [f"| run_s ({r['generations']} generations, compile excluded) | {r['run_s']:.1f} s |",
                  f"| run: mean / last generation | {r['mean_generation_s']:.3f} / "
                  f"{r['last_generation_s']:.3f} s |"]
    for k, v in res["stages"].items():
        lines.append(f"| stage {k} | {v:.3f} s |")
    for k, v in res["robots"].items():
        lines.append(f"| generation_s robot {k} | {v:.3f} s |")
    for k, v in res["scaling_particles"].items():
        lines.append(f"| generation_s {k} particles | {v:.3f} s |")
    for k, v in res["scaling_samples"].items():
        lines.append(f"| generation_s {k} samples | {v:.3f} s |")
    if res["baseline_one_at_a_time_s"] is not None:
        lines.append(f"| the swarm one design at a time | {res['baseline_one_at_a_time_s']:.2f} s |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
