#!/usr/bin/env bash
# Runs the Rust (tch) and PyTorch versions of the same model and step on the CPU with the same
# thread count and prints each figure with the Rust/PyTorch ratio of times (< 1: Rust faster).
#   learn/bench/run.sh [THREADS]   (from the repository root, with the venv set up)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
threads="${1:-2}"
export VIRTUAL_ENV="$root/.venv" PATH="$root/.venv/bin:$PATH" LIBTORCH_USE_PYTORCH=1
cd "$root"
cargo build --release -q -p skysense-learn --example bench_train
target="${CARGO_TARGET_DIR:-$root/target}"
rust="$("$target/release/examples/bench_train" "$threads")"
py="$(python "$root/learn/bench/bench_train.py" "$threads")"
python - "$rust" "$py" <<'PY'
import sys
parse = lambda s: {(l.split()[1], l.split()[2]): float(l.split()[3]) for l in s.splitlines() if l.startswith("bench ")}
rust, py = parse(sys.argv[1]), parse(sys.argv[2])
print(f"{'backbone':8} {'metric':32} {'rust':>12} {'pytorch':>12} {'time ratio rust/pt':>20}")
for (b, m), r in rust.items():
    p = py[(b, m)]
    ratio = "" if m == "params" else f"{(p / r if m.startswith('train') else r / p):.2f}"
    print(f"{b:8} {m:32} {r:12.3f} {p:12.3f} {ratio:>20}")
PY
