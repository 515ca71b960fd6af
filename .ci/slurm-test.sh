#!/usr/bin/env bash
# The farm path against a real Slurm (docs/farm.md): a one-node cluster in a temporary
# directory (munged, slurmctld and slurmd on non-default ports), `tricut plan --slurm` for a
# small scene, submit.sh (prepare -> an array of 4 windows -> merge, chained with afterok), a
# bounded wait, and `tricut compare --bits` of the merged EXR against a single-process render.
#
# When the Slurm daemons are missing it installs Debian's slurm-wlm and munge (as root, with
# apt-get). When they still cannot be had or cannot run here, it says so and runs the same
# scripts by hand, each task with SLURM_ARRAY_TASK_ID set, with the same check. The last line
# says which of the two ran. It stops every daemon it started, whatever happens.
#
# Usage: .ci/slurm-test.sh [path/to/tricut]   (default: target/release/tricut)
# Takes ~15 s with the daemons on the 2-core CI machine (most of it slurmd registering and the
# scheduler's passes), ~2 s by hand.
set -uo pipefail
cd "$(dirname "$0")/.."
TRICUT="$(realpath "${1:-target/release/tricut}")"
SCENE="$(realpath scenes/cornell.toml)"
SMALL=(--width 24 --height 24 --spp 1 --vpls 64 --irradiance-points 2048 --method reference)
start=$(date +%s)
work="$(mktemp -d "${TMPDIR:-/tmp}/tricut-slurm.XXXXXX")"
pids=()
cleanup() {
    for p in "${pids[@]}"; do
        kill "$p" 2>/dev/null
    done
    for p in "${pids[@]}"; do
        for _ in 1 2 3 4 5 6 7 8 9 10; do kill -0 "$p" 2>/dev/null || break; sleep 0.2; done
        kill -9 "$p" 2>/dev/null
    done
    rm -rf "$work"
}
trap cleanup EXIT
note() { echo "slurm-test: $*"; }
fail() { echo "slurm-test: FAILED: $*" >&2; exit 1; }

# The reference image: one process, the whole frame.
"$TRICUT" render "$SCENE" "${SMALL[@]}" -q -o "$work/single.exr" || fail "single-process render"
"$TRICUT" plan "$SCENE" --windows 4 "${SMALL[@]}" --slurm "$work/jobs" --tricut "$TRICUT" >/dev/null ||
    fail "tricut plan --slurm"

have_slurm() { command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v sbatch >/dev/null &&
    command -v munged >/dev/null; }
why=""
if ! have_slurm; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        note "installing slurm-wlm and munge (Debian packages)"
        DEBIAN_FRONTEND=noninteractive timeout 600 apt-get install -y --no-install-recommends slurm-wlm munge \
            >"$work/apt.log" 2>&1 || note "apt-get install failed (tail of its log follows)"
        tail -n 3 "$work/apt.log" 2>/dev/null | sed 's/^/  apt: /'
    fi
    have_slurm || why="slurmctld, slurmd, sbatch or munged is not installed and could not be installed"
fi

ran_daemons() {
    local host conf
    host="$(hostname -s)"
    mkdir -p "$work/state" "$work/spool" "$work/munge"
    chmod 700 "$work/munge"
    # munged with its own key and socket, so a munged already running here is not disturbed.
    head -c 1024 /dev/urandom >"$work/munge/munge.key" && chmod 400 "$work/munge/munge.key"
    munged --force --key-file="$work/munge/munge.key" --socket="$work/munge/socket" \
        --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" \
        --seed-file="$work/munge/seed" >"$work/munged.out" 2>&1 || { why="munged did not start: $(tail -n 1 "$work/munged.out")"; return 1; }
    sleep 0.5
    [ -s "$work/munge/munged.pid" ] && pids+=("$(cat "$work/munge/munged.pid")")
    conf="$work/slurm.conf"
    cat >"$conf" <<CONF
ClusterName=tricutci
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
AuthInfo=socket=$work/munge/socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/builtin
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=10 State=UP
CONF
    export SLURM_CONF="$conf"
    slurmctld -D -f "$conf" >"$work/slurmctld.out" 2>&1 &
    pids+=("$!")
    slurmd -D -f "$conf" -N "$host" >"$work/slurmd.out" 2>&1 &
    pids+=("$!")
    # The node must come up idle (bounded: 30 s).
    local t=0
    until sinfo -h -N -o '%t' 2>/dev/null | grep -q '^idle'; do
        sleep 1
        t=$((t + 1))
        if [ $t -ge 30 ] || ! kill -0 "${pids[-1]}" 2>/dev/null || ! kill -0 "${pids[-2]}" 2>/dev/null; then
            why="the daemons did not bring the node up within 30 s: $(tail -n 1 "$work/slurmctld.log" 2>/dev/null) / $(tail -n 1 "$work/slurmd.log" 2>/dev/null)"
            return 1
        fi
    done
    note "cluster up after ${t} s: $(sinfo -h -o '%P %a %D %t')"
    local out
    out="$(sh "$work/jobs/submit.sh")" || { why="submit.sh failed: $out"; return 1; }
    note "submitted: $out"
    # Wait for every job to leave the queue (bounded: 120 s).
    t=0
    while [ -n "$(squeue -h -o %i 2>/dev/null)" ]; do
        sleep 1
        t=$((t + 1))
        [ $t -ge 120 ] && fail "jobs still queued after 120 s: $(squeue -h -o '%i %T %r')"
    done
    note "jobs done after ${t} s"
    for f in "$work"/jobs/logs/*.out; do
        [ -s "$f" ] && { echo "--- ${f##*/}"; sed 's/^/  /' "$f"; }
    done
    return 0
}

mode=""
if [ -z "$why" ]; then
    if ran_daemons; then
        mode="a real Slurm (slurmctld + slurmd on 127.0.0.1:16817/16818, munge auth)"
    else
        note "the Slurm daemons cannot run here: $why"
        for f in slurmctld.log slurmd.log munged.out; do
            [ -s "$work/$f" ] && tail -n 5 "$work/$f" | sed "s/^/  $f: /"
        done
    fi
fi
if [ -z "$mode" ]; then
    note "NOT a real Slurm: $why"
    note "running the same job scripts by hand, each array task with SLURM_ARRAY_TASK_ID set"
    rm -rf "$work/jobs/parts"/* "$work/jobs/logs"/*
    bash "$work/jobs/prepare.sbatch" || fail "prepare.sbatch"
    for task in 0 1 2 3; do
        SLURM_ARRAY_TASK_ID=$task bash "$work/jobs/render.sbatch" || fail "render.sbatch task $task"
    done
    bash "$work/jobs/merge.sbatch" || fail "merge.sbatch"
    mode="the job scripts by hand (SLURM_ARRAY_TASK_ID=0..3), no Slurm daemons"
fi
[ -f "$work/jobs/cornell.exr" ] || fail "no merged image $work/jobs/cornell.exr"
"$TRICUT" compare --bits "$work/jobs/cornell.exr" "$work/single.exr" || fail "the merged EXR differs from the single render"
note "passed in $(($(date +%s) - start)) s through $mode: merged 4 windows == single-process render, bit for bit"
