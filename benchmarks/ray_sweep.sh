#!/usr/bin/env bash
# A four-job Hydra sweep of `pbga` on a local, localhost-only Ray cluster.
#
#   bash benchmarks/ray_sweep.sh            # from the repository root
#
# What it does:
#   1. makes (or reuses) a virtual environment of its own and installs the project with
#      its `ray` extra there (hydra-ray-launcher, Ray and some 55 more packages);
#   2. starts a one-node Ray cluster on 127.0.0.1 (`ray start --head`);
#   3. runs `pbga -m hydra/launcher=ray robot=hermes,pioneer seed=0,1` with tiny settings
#      (seconds a job) against that cluster;
#   4. checks that the sweep made four run folders, each with a summary.json, and prints
#      them;
#   5. stops the cluster (`ray stop`, in an EXIT trap, so also on failure) and prints how
#      long the whole script, the environment (venv and pip install) and the sweep took.
# It exits non-zero when any step fails.
#
# Environment:
#   RAY_SWEEP_VENV   the virtual environment (default /tmp/pbga-ray-venv); kept between
#                    runs, so a second run only checks the install
#   RAY_SWEEP_PYTHON the interpreter that makes it (default python3, >= 3.11)
#   RAY_SWEEP_KEEP   1 keeps the work folder (sweep outputs, Ray logs) after a success;
#                    after a failure it is always kept
set -euo pipefail

# The settings that make each job take seconds. Change them here.
TINY_SETTINGS="mdb.iterations=3 pbga.population=30 mdb.evaluation_episodes=2 mdb.evaluation_steps=3 mdb.trace_steps=5 mdb.start_perceptions=4 mdb.horizon=2 progress=none"

VENV="${RAY_SWEEP_VENV:-/tmp/pbga-ray-venv}"
PYTHON="${RAY_SWEEP_PYTHON:-python3}"
KEEP="${RAY_SWEEP_KEEP:-0}"
# torch is pinned: this version is a local CPU build here, while an unpinned torch would
# download a multi-GB CUDA build.
TORCH_PIN="torch==2.13.0"
# CPUs the cluster offers, and CPUs each sweep job asks for: 1 runs two jobs at a time on
# a 2-core machine (each job runs torch with threads=1).
CLUSTER_CPUS=2
JOB_CPUS=1
# Object store of the cluster: the jobs pass only their configs and results through it.
OBJECT_STORE_BYTES=$((200 * 1024 * 1024))

now() { date +%s.%N; }
seconds() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }
say() { printf '\n==> %s\n' "$*"; }

T_START=$(now)
T_INSTALL=""
T_SWEEP_START=""
T_SWEEP_END=""
CLUSTER_STARTED=0
OK=0

if [[ ! -f pyproject.toml || ! -d pbga_torch ]]; then
    echo "ray_sweep.sh: run it from the repository root (bash benchmarks/ray_sweep.sh)" >&2
    exit 2
fi

# A work folder for this run: Ray's session files and logs, its auth token, the sweep.
WORK="$(mktemp -d /tmp/pbga-ray-sweep.XXXXXX)"
SWEEP_DIR="$WORK/multirun"

on_exit() {
    local rc=$?
    set +e
    if [[ "$CLUSTER_STARTED" == 1 ]]; then
        say "stopping the Ray cluster"
        # `ray stop` ends this user's Ray processes; the script refused to start when
        # another cluster was already running, so they are this script's own.
        "$VENV/bin/ray" stop >"$WORK/ray_stop.log" 2>&1 || tail -n 20 "$WORK/ray_stop.log"
        tail -n 1 "$WORK/ray_stop.log"
    fi
    local t_end
    t_end=$(now)
    say "durations"
    [[ -n "$T_INSTALL" ]] && echo "install: $(seconds "$T_START" "$T_INSTALL") s (venv and pip install)"
    if [[ -n "$T_SWEEP_END" ]]; then
        echo "sweep:   $(seconds "$T_SWEEP_START" "$T_SWEEP_END") s"
    elif [[ -n "$T_SWEEP_START" ]]; then
        echo "sweep:   $(seconds "$T_SWEEP_START" "$t_end") s (did not finish)"
    fi
    echo "total:   $(seconds "$T_START" "$t_end") s"
    if [[ "$OK" == 1 && "$rc" == 0 && "$KEEP" != 1 ]]; then
        rm -rf "$WORK"
    else
        echo "work folder kept: $WORK"
    fi
    if [[ "$rc" == 0 ]]; then echo "ray_sweep.sh: OK"; else echo "ray_sweep.sh: FAILED (exit $rc)" >&2; fi
    exit "$rc"
}
trap on_exit EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# --- 1. the virtual environment -------------------------------------------------------
say "virtual environment $VENV"
if [[ ! -x "$VENV/bin/python" ]]; then
    "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet "$TORCH_PIN" -e ".[ray]" >"$WORK/pip.log" 2>&1 \
    || { tail -n 30 "$WORK/pip.log"; exit 1; }
T_INSTALL=$(now)
"$VENV/bin/python" -m pip check
"$VENV/bin/python" - <<'EOF'
from importlib.metadata import version
print("  ".join(f"{n} {version(n)}" for n in
      ("ray", "hydra-ray-launcher", "cloudpickle", "hydra-core", "torch")))
EOF

# --- 2. a localhost-only Ray cluster --------------------------------------------------
# Ray's processes and the driver (pbga) read these:
# - no usage statistics;
export RAY_USAGE_STATS_ENABLED=0
# - the head's node IP is 127.0.0.1: Ray turns a loopback --node-ip-address into "a
#   remotely reachable" address, found with a UDP socket towards 8.8.8.8, unless it runs
#   without multi-node support; a one-node cluster needs none;
export RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0
# - Ray's dashboard process asks the cloud metadata service (169.254.169.254,
#   metadata.google.internal) which cloud it is on, and posts a "usage stats disabled"
#   note to usage-stats.ray.io, even with usage stats off. Send HTTP(S) through a proxy
#   address where nothing listens, so those fail at once on this machine; the cluster's
#   own traffic (gRPC, HTTP between its processes) goes to 127.0.0.1 and skips it.
DEAD_PORT=$("$VENV/bin/python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
export http_proxy="http://127.0.0.1:$DEAD_PORT" https_proxy="http://127.0.0.1:$DEAD_PORT"
export HTTP_PROXY="$http_proxy" HTTPS_PROXY="$https_proxy"
export no_proxy="127.0.0.1,localhost,::1" NO_PROXY="127.0.0.1,localhost,::1"
export RAY_USAGE_STATS_REPORT_URL="http://127.0.0.1:$DEAD_PORT/"
# - Ray turns token authentication on by default: make a token for this cluster only, in
#   the work folder (not ~/.ray).
"$VENV/bin/python" -c 'import secrets; print(secrets.token_hex(32))' >"$WORK/auth_token"
chmod 600 "$WORK/auth_token"
export RAY_AUTH_TOKEN_PATH="$WORK/auth_token"

# `ray stop` (the clean-up) ends every Ray process of this user, so leave a cluster that
# is already running alone.
if pgrep -u "$(id -u)" -x gcs_server >/dev/null || pgrep -u "$(id -u)" -x raylet >/dev/null; then
    echo "ray_sweep.sh: a Ray cluster is already running on this machine; stop it first" >&2
    exit 1
fi

free_port() { "$VENV/bin/python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
GCS_PORT=$(free_port)
CLIENT_PORT=$(free_port)
ADDRESS="127.0.0.1:$GCS_PORT"
say "starting a Ray cluster at $ADDRESS ($CLUSTER_CPUS CPUs)"
CLUSTER_STARTED=1
"$VENV/bin/ray" start --head \
    --node-ip-address=127.0.0.1 \
    --port="$GCS_PORT" \
    --ray-client-server-port="$CLIENT_PORT" \
    --include-dashboard=false \
    --disable-usage-stats \
    --num-cpus="$CLUSTER_CPUS" \
    --num-gpus=0 \
    --object-store-memory="$OBJECT_STORE_BYTES" \
    --temp-dir="$WORK/ray" \
    >"$WORK/ray_start.log" 2>&1 \
    || { tail -n 30 "$WORK/ray_start.log"; exit 1; }
grep -E "Ray runtime started|Local node IP" "$WORK/ray_start.log" | sed 's/\x1b\[[0-9;]*m//g'

# --- 3. the sweep ---------------------------------------------------------------------
# - init.address joins the cluster above;
# - remote.num_cpus: the CPUs each job asks for (see JOB_CPUS).
say "sweep: robot=hermes,pioneer seed=0,1 into $SWEEP_DIR"
T_SWEEP_START=$(now)
# shellcheck disable=SC2086  # TINY_SETTINGS is a list of overrides
"$VENV/bin/pbga" -m hydra/launcher=ray \
    "hydra.launcher.ray.init.address='$ADDRESS'" \
    "hydra.launcher.ray.remote.num_cpus=$JOB_CPUS" \
    robot=hermes,pioneer seed=0,1 \
    $TINY_SETTINGS \
    "hydra.sweep.dir=$SWEEP_DIR" \
    2>&1 | tee "$WORK/sweep.log"
T_SWEEP_END=$(now)

# --- 4. the four run folders ----------------------------------------------------------
# Each job writes its folder (hydra.sweep.subdir, e.g. 0_hermes_seed0) under the sweep
# folder, and summary.json into it when it succeeds.
say "run folders"
shopt -s nullglob
runs=("$SWEEP_DIR"/*/)
missing=0
for run in "${runs[@]}"; do
    run="${run%/}"
    if [[ -f "$run/summary.json" ]]; then
        echo "--- $run/summary.json"
        "$VENV/bin/python" - "$run/summary.json" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
# The run's settings and the task's scores (the rest is per iteration).
line = {**s["run"], **(s.get("task") or {})}
print("  " + " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in line.items()))
EOF
    else
        echo "MISSING: $run/summary.json" >&2
        missing=$((missing + 1))
    fi
done
if [[ "${#runs[@]}" != 4 || "$missing" != 0 ]]; then
    echo "ray_sweep.sh: expected 4 run folders with a summary.json in $SWEEP_DIR," \
        "found ${#runs[@]} folders, $missing of them without one" >&2
    exit 1
fi
echo "4 run folders, each with a summary.json"
OK=1
