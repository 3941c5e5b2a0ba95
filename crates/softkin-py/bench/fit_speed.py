"""Speed of the Python package's fits against the Rust figures (BENCHMARKS.md, "Python package").

    cargo run --release -p softkin --example bench_datasets -- /tmp/bench
    pip install ./crates/softkin-py            # the release wheel
    python crates/softkin-py/bench/fit_speed.py /tmp/bench

and, in the same session, `cargo bench -p softkin --bench fit` for the Rust side: the same
samples (crates/softkin/benches/shapes.rs). Times are from time.perf_counter, the median of the
repeats.
"""

import statistics
import sys
import time

import softkin


def median_time(f, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times), min(times), max(times)


def main(folder):
    batch = softkin.Dataset.load(f"{folder}/batch.npz")
    paths = batch.paths
    n = len(paths)
    print(f"softkin {softkin.__version__} from {softkin.__file__}")
    print(f"batch: {paths.shape} float64, {paths.nbytes / 1e6:.0f} MB")
    softkin.fit_batch(paths[:200], "hermite")  # warm up
    for label, kwargs in [("one thread", {"threads": 1}), ("all cores", {})]:
        med, lo, hi = median_time(lambda: softkin.fit_batch(paths, "hermite", **kwargs), 5)
        print(
            f"fit_batch hermite, {label}: {med / n * 1e6:.2f} µs per fit "
            f"({lo / n * 1e6:.2f}–{hi / n * 1e6:.2f}), {n / med:,.0f} fits/s"
        )
    one = softkin.Dataset.load(f"{folder}/one.npz")[0].paths
    for model, calls in [("pcc", 20000), ("epcc", 10000), ("hermite", 5000)]:
        softkin.fit(one, model)

        def loop():
            for _ in range(calls):
                softkin.fit(one, model)

        med, lo, hi = median_time(loop, 7)
        print(
            f"fit one sample/{model}: {med / calls * 1e6:.2f} µs per call "
            f"({lo / calls * 1e6:.2f}–{hi / calls * 1e6:.2f})"
        )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else ".")
