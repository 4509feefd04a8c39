"""Where one Jacobian's rollouts run: per-thread CPU of one finite-difference batch of
adrc_mj.identify's residual (the benchmark's two-mass log, 6 parameters: 6 columns, 6
distinct rollouts), with the default rollout threads (fit.rollout_threads()) and with one.

Reads each thread's CPU time from /proc/self/task/*/stat (Linux) while the call runs.

    nice -n 10 .venv/bin/python scripts/identify_thread_split.py
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np

from adrc_mj.identification import bench, fit, plan

FACTORS = {"inertia": 1.2, "motor_inertia": 0.9, "stiffness": 0.8, "shaft_damping": 1.5,
           "friction": 1.5}
FREE = [*FACTORS, "delay"]


def cpu_by_thread() -> dict[str, float]:
    """CPU time (s, user + system) per thread id of this process."""
    tick, out = os.sysconf("SC_CLK_TCK"), {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except FileNotFoundError:  # a thread that ended meanwhile
            continue
        out[tid] = (int(fields[11]) + int(fields[12])) / tick
    return out


def main() -> None:
    rig = bench.hidden_rig("two_mass", FACTORS, delay=1.5e-3)
    log = bench.bench_log(rig, plan.excitation("two_mass", duration=20.0).u, 1e-3, seed=0)
    path = fit._model_path("two_mass", {"two_mass": 1})
    for n_threads in (None, 1):
        problem = fit.Problem(path, log.part(0, 14000), FREE, n_threads=n_threads)
        residual, x0 = problem.vector_residual(), problem.params.as_vector()
        columns = x0[:, None] + np.diag(np.full(x0.size, 1e-3))
        seen: dict[str, float] = {}
        stop = threading.Event()

        def sample() -> None:
            while not stop.is_set():
                seen.update(cpu_by_thread())
                time.sleep(0.02)

        before, sampler = cpu_by_thread(), threading.Thread(target=sample)
        main_id = str(threading.get_native_id())
        sampler.start()
        wall, cpu = time.perf_counter(), time.process_time()
        residual(columns)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        stop.set()
        sampler.join()
        seen.update(cpu_by_thread())
        used = {t: v - before.get(t, 0.0) for t, v in seen.items()}
        workers = sorted((v for t, v in used.items()
                          if t != main_id and t != str(sampler.native_id) and v > 0.05),
                         reverse=True)
        print(f"n_threads {problem.n_threads}: {problem.rollouts} rollouts, wall {wall:.2f} s, "
              f"process CPU {cpu:.2f} s; main thread {used.get(main_id, 0.0):.2f} s CPU, "
              f"rollout worker threads {[round(w, 2) for w in workers]} s CPU; "
              f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
