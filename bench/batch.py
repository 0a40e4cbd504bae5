"""Batch conversion speed: the whole shared library (every sequence and glTF sample in
``../shared/data``) serially in this process, through the local process pool, and
through a Dask LocalCluster; then a rerun with nothing changed.

Figures are ratios within one run (the machine may be shared): the pool's speed-up
over the serial run, the LocalCluster's time against the pool's (with and without
starting the cluster), and the rerun's time as a percentage of the pool's first run,
in this process and as a ``meshseq batch`` command (interpreter start included).
Each configuration runs ``--repeat`` times, interleaved, into a fresh output folder;
the best time counts.  Every configuration's outputs are checked to be the same bytes.
Also prints the CPU seconds used per second of each run (how many cores it got) and each
asset's measured peak memory against the batch's estimate.

    python3 -m bench.batch [--source DIR ...] [--jobs 2] [--dask-local 2] [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from meshseq import batch as mb

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SOURCE = PROJECT_ROOT.parent / "shared" / "data"


def _outputs(outdir: Path) -> dict[str, bytes]:
    return {str(p.relative_to(outdir)): p.read_bytes() for p in sorted(outdir.rglob("*"))
            if p.is_file() and p.name not in (mb.MANIFEST, mb.LOCK)}


def _within_half_a_step(record: dict, outdir: Path) -> bool:
    """The output decodes to the input (read again by the converters) within half a
    quantisation step per coordinate, plus the float32 rounding of the coordinate."""
    import numpy as np

    import meshseq_converters
    import meshseq_format as msq
    from meshseq_converters import gltf_extension

    data = (outdir / record["output"]).read_bytes()
    stream = gltf_extension.stream(data) if record["output"].endswith(".msq.glb") else data
    decoded = msq.decode(stream)
    original = meshseq_converters.load(record["input"], base=record["base"])
    limit = 0.5 * msq.inspect(stream)["step"] * (1 + 1e-6) + float(np.abs(original.positions).max()) * 2.0 ** -23
    return bool(np.abs(decoded.positions - original.positions).max() <= limit)


def _cpu() -> float:
    """CPU seconds of this process and of its finished children (pool and Dask workers)."""
    return sum(getattr(resource.getrusage(who), field) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
               for field in ("ru_utime", "ru_stime"))


def _timed(run) -> tuple[float, list[dict]]:
    start = time.perf_counter()
    records = run()
    return time.perf_counter() - start, records


def _load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--source", nargs="+", default=[str(DEFAULT_SOURCE)], help="what to convert")
    parser.add_argument("--jobs", type=int, default=mb.usable_cores(), help="local pool size (default: cores)")
    parser.add_argument("--dask-local", type=int, default=2, help="LocalCluster workers (0: skip Dask)")
    parser.add_argument("--repeat", type=int, default=2, help="runs per configuration; the best counts")
    args = parser.parse_args(argv)
    missing = [s for s in args.source if not os.path.exists(s)]
    if missing:
        print(f"bench.batch: {', '.join(missing)} not found", file=sys.stderr)
        return 1 if os.environ.get("CI", "").lower() == "true" else 0

    work = Path(tempfile.mkdtemp(prefix="meshseq-bench-batch-"))
    import meshseq_format as msq
    from meshseq.demo import demo_sequence
    msq.decode(msq.encode(demo_sequence(frames=4, resolution=6)))  # this process's kernels loaded, as a pool's are not
    print(f"load average before: {_load()}  (cores: {mb.usable_cores()})")
    times: dict[str, list[float]] = {"serial": [], "pool": [], "dask batch": [], "dask with start": []}
    cores: dict[str, list[float]] = {name: [] for name in times}  # CPU seconds per wall second
    outputs: dict[str, dict[str, bytes]] = {}
    records: list[dict] = []
    for r in range(args.repeat):
        cpu = _cpu()
        seconds, _ = _timed(lambda: mb.batch(args.source, work / f"serial{r}", jobs=1))
        times["serial"].append(seconds)
        cores["serial"].append((_cpu() - cpu) / seconds)
        outputs["serial"] = _outputs(work / f"serial{r}")
        cpu = _cpu()
        seconds, records = _timed(lambda: mb.batch(args.source, work / f"pool{r}", jobs=args.jobs))
        times["pool"].append(seconds)
        cores["pool"].append((_cpu() - cpu) / seconds)
        outputs["pool"] = _outputs(work / f"pool{r}")
        if args.dask_local:
            start, cpu = time.perf_counter(), _cpu()
            with mb.dask_client(local_workers=args.dask_local) as client:
                seconds, _ = _timed(lambda: mb.batch(args.source, work / f"dask{r}", executor=client))
            times["dask batch"].append(seconds)
            times["dask with start"].append(time.perf_counter() - start)
            cores["dask with start"].append((_cpu() - cpu) / times["dask with start"][-1])
            outputs["dask"] = _outputs(work / f"dask{r}")
    print(f"load average after:  {_load()}")
    failed = [rec["output"] for rec in records if rec["status"] != "ok"]
    same = all(o == outputs["serial"] for o in outputs.values())
    best = {name: min(values) for name, values in times.items() if values}

    rerun_api, again = _timed(lambda: mb.batch(args.source, work / "pool0", jobs=args.jobs))
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "meshseq", "batch", *args.source, "-o", str(work / "pool0")],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rerun_cli = time.perf_counter() - start
    skipped = sum(1 for rec in again if rec.get("skipped"))
    exact = sum(_within_half_a_step(rec, work / "pool0") for rec in records if rec["status"] == "ok")

    print(f"\n{len(records)} assets ({len(failed)} failed{': ' + ', '.join(failed) if failed else ''}), "
          f"{sum(rec.get('input_bytes') or 0 for rec in records) / 2**20:.1f} MiB in, "
          f"{sum(rec.get('bytes') or 0 for rec in records) / 2**20:.2f} MiB out; "
          f"outputs identical in every configuration: {same}; decoded within half a step of the input: "
          f"{exact} of {len(records) - len(failed)}")
    print(f"\nbest of {args.repeat} (all times in s; runs interleaved; cores = CPU seconds per second):")
    for name, values in times.items():
        if values:
            used = f"   cores {', '.join(f'{c:.2f}' for c in cores[name])}" if cores[name] else ""
            print(f"  {name:<16} {best[name]:7.2f}   ({', '.join(f'{v:.2f}' for v in values)}){used}")
    print(f"\nlocal pool of {args.jobs} over serial: {best['serial'] / best['pool']:.2f}x faster")
    if args.dask_local:
        print(f"Dask LocalCluster({args.dask_local}) against the local pool: {best['dask batch'] / best['pool']:.2f}x "
              f"the time ({best['dask with start'] / best['pool']:.2f}x with starting the cluster)")
    print(f"rerun, nothing changed ({skipped} of {len(again)} skipped): {rerun_api:.3f} s in this process = "
          f"{100 * rerun_api / best['pool']:.2f} % of the pool's first run; as 'meshseq batch' {rerun_cli:.2f} s = "
          f"{100 * rerun_cli / best['pool']:.1f} %")
    print("\npeak resident memory against the estimate (MiB), pool run:")
    for rec in sorted(records, key=lambda x: -(x.get("memory_estimate") or 0)):
        print(f"  {rec['output']:<52} {rec['frames']:>5} x {rec['vertices']:>6,}  "
              f"peak {(rec['peak_rss_bytes'] or 0) / 2**20:7.1f}  estimate {rec['memory_estimate'] / 2**20:7.1f}")
    return 0 if same and not failed and exact == len(records) else 1


if __name__ == "__main__":
    sys.exit(main())
