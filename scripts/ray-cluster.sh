#!/usr/bin/env bash
# A one-machine Ray cluster on loopback only (127.0.0.1) for gaitbot's ray backend, its
# tests and benchmarks: a head node whose --num-cpus CPUs run that many Ray worker processes.
#
#   bash scripts/ray-cluster.sh start [--port 6379] [--num-cpus N] [--dir DIR]
#   bash scripts/ray-cluster.sh stop  [--dir DIR] [--grace S]
#
# start: the head with --num-cpus CPUs (default: all cores); prints the address to give
#   gaitbot (--address 127.0.0.1:PORT). Every port Ray opens is bound to 127.0.0.1. The
#   cluster uses Ray's token authentication: the token is $RAY_AUTH_TOKEN if set, else
#   ~/.ray/auth_token (made here if missing); a driver on this machine finds it there.
# stop: ends exactly the processes this script started (the process group it recorded in
#   DIR/pgids, and their children), never every Ray on the machine (unlike 'ray stop'):
#   SIGTERM, then SIGKILL after S seconds (default 30: Ray drains for up to 30 s).
# DIR (default $GAITBOT_RAY_DIR or /tmp/gaitbot-ray-$UID) holds the head's log and the
# process group; Ray's own temp files and logs go in /tmp/gbray-XXXXXX (named in
# DIR/ray-temp-dir; Ray's socket paths must stay short), kept after stop for the logs. Ray keeps a loopback node on loopback only on one machine; for a
# cluster of several machines see docs/ray.md.
set -euo pipefail

cmd="${1:-}"; shift || true
port=6379; num_cpus=""; grace=30
dir="${GAITBOT_RAY_DIR:-/tmp/gaitbot-ray-$(id -u)}"
while [ $# -gt 0 ]; do
  case "$1" in
    --port) port="$2"; shift 2 ;;
    --num-cpus) num_cpus="$2"; shift 2 ;;
    --grace) grace="$2"; shift 2 ;;
    --dir) dir="$2"; shift 2 ;;
    *) echo "ray-cluster.sh: unknown option $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done

here="$(cd "$(dirname "$0")/.." && pwd)"
ray_bin="${RAY:-}"
if [ -z "$ray_bin" ]; then
  if [ -x "$here/.venv/bin/ray" ]; then ray_bin="$here/.venv/bin/ray"; else ray_bin="$(command -v ray || true)"; fi
fi
# Keep Ray on 127.0.0.1: without this Ray rewrites a loopback --node-ip-address to the
# machine's outward address and listens on every interface (it also means one node only).
export RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0

wait_for() {  # wait_for PID LOG SECONDS: until Ray says it started, or fail
  local pid="$1" log="$2" t="$3"
  for _ in $(seq 1 $((t * 5))); do
    grep -q "Ray runtime started" "$log" 2>/dev/null && return 0
    kill -0 "$pid" 2>/dev/null || { echo "ray-cluster.sh: ray start failed: $(grep -m1 -E 'Error|PANIC' "$log")" >&2; return 1; }
    sleep 0.2
  done
  echo "ray-cluster.sh: Ray did not start within ${t}s; see $log" >&2
  return 1
}

members() {  # pids in the given process groups and every process below them (one ps snapshot)
  ps -e -o pid=,ppid=,pgid= | awk -v groups=" $* " '
    { pid[NR] = $1; ppid[NR] = $2; pg[NR] = $3 }
    END {
      for (i = 1; i <= NR; i++) if (index(groups, " " pg[i] " ")) keep[pid[i]] = 1
      do { grew = 0
        for (i = 1; i <= NR; i++) if (!(pid[i] in keep) && (ppid[i] in keep)) { keep[pid[i]] = 1; grew = 1 }
      } while (grew)
      for (p in keep) print p
    }'
}

stop_cluster() {
  [ -f "$dir/pgids" ] || { echo "ray-cluster.sh: no cluster recorded in $dir"; return 0; }
  local pgids pids
  pgids="$(cat "$dir/pgids")"
  # every process of the recorded groups, and their children (Ray's workers start their own groups)
  pids="$(members $pgids)"
  for p in $pids; do kill -TERM "$p" 2>/dev/null || true; done
  for _ in $(seq 1 $((grace * 5))); do
    alive=""; for p in $pids; do kill -0 "$p" 2>/dev/null && alive="$alive $p"; done
    [ -z "$alive" ] && break
    sleep 0.2
  done
  for p in $pids; do kill -KILL "$p" 2>/dev/null || true; done
  rm -f "$dir/pgids"
  echo "ray cluster stopped ($dir)"
}

case "$cmd" in
  start)
    [ -n "$ray_bin" ] || { echo "ray-cluster.sh: ray is not installed: pip install 'gaitbot[ray]'" >&2; exit 2; }
    if [ -f "$dir/pgids" ]; then
      echo "ray-cluster.sh: a cluster is already recorded in $dir; stop it first: bash $0 stop --dir $dir" >&2
      exit 2
    fi
    mkdir -p "$dir"
    # Ray's own files go in a short folder: its socket paths must stay under 107 bytes
    ray_tmp="$(mktemp -d /tmp/gbray-XXXXXX)"
    echo "$ray_tmp" > "$dir/ray-temp-dir"
    if [ -z "${RAY_AUTH_TOKEN:-}" ] && [ -z "${RAY_AUTH_TOKEN_PATH:-}" ] && [ ! -s "$HOME/.ray/auth_token" ]; then
      "$ray_bin" get-auth-token --generate >/dev/null
    fi
    cpus=(); [ -n "$num_cpus" ] && cpus=(--num-cpus "$num_cpus")
    : > "$dir/pgids"
    setsid "$ray_bin" start --head --port "$port" --node-ip-address 127.0.0.1 "${cpus[@]}" \
      --include-dashboard=false --disable-usage-stats --temp-dir "$ray_tmp" --block \
      > "$dir/head.log" 2>&1 < /dev/null &
    head=$!
    echo "$head" >> "$dir/pgids"
    wait_for "$head" "$dir/head.log" 180 || { grace=5 stop_cluster; exit 1; }
    echo "ray cluster on 127.0.0.1:$port (${num_cpus:-all} CPU(s)); logs in $dir and $ray_tmp"
    echo "use it: gaitbot evolve --backend ray --address 127.0.0.1:$port ..."
    echo "stop it: bash $0 stop --dir $dir"
    ;;
  stop) stop_cluster ;;
  *) echo "usage: bash $0 start|stop [options]  (see the header of $0)" >&2; exit 2 ;;
esac
