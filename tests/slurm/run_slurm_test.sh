#!/usr/bin/env bash
# Integration test of scripts/slurm/submit against a real single-node Slurm cluster.
#
#   tests/slurm/run_slurm_test.sh PKMX SOURCE_DIR
#
# Installs Debian's Slurm (slurmctld slurmd slurm-client munge) when it is missing and this is
# root, writes a private slurm.conf (one node on 127.0.0.1, free ports, every state file, socket
# and log in a temporary folder), starts slurmctld and slurmd directly in the background (no
# systemd; munged too when auth/none is not available), then:
#   1. checks the submit script's refusals and --print without a cluster;
#   2. runs tests/cli/small.toml as a 3-task array plus merge through the submit script and
#      compares the merged file with a single-process `pkmx explore` (h5diff -r, no differences);
#   3. makes task 2 of another run fail: the merge job must be cancelled, not left waiting;
#      then submits the same run again with the real pkmx: the finished shards are kept, the
#      failed one is computed, the merge runs and equals the single run;
#   4. requeues a finished task (scontrol requeue): it must complete again, its shard unchanged;
#   5. requeues a task of a larger job while it runs (as preemption does): it must stop on
#      SIGTERM with a checkpoint, run again, resume, and the merge must equal the single run.
# Stops every daemon it started, by the PIDs it recorded, and removes its folder, whatever
# happens. Exit 0 = pass, 1 = fail, 77 = skipped (Slurm cannot be had on this machine).
set -uo pipefail

say() { echo "slurm test: $*"; }
skip() { say "SKIP: $*"; exit 77; }

[ $# -eq 2 ] || { echo "usage: $0 PKMX SOURCE_DIR" >&2; exit 2; }
PKMX=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
SRC=$(cd "$2" && pwd)
SUBMIT="$SRC/scripts/slurm/submit"
[ -x "$PKMX" ] || { say "FAIL: no pkmx binary at $PKMX"; exit 1; }
[ -f "$SUBMIT" ] || { say "FAIL: no $SUBMIT"; exit 1; }
command -v h5diff >/dev/null 2>&1 || skip "h5diff not found (Debian package hdf5-tools; scripts/setup installs it)"
command -v python3 >/dev/null 2>&1 || skip "python3 not found (used to pick free ports)"

started=$(date +%s)
elapsed() { echo $(($(date +%s) - started)); }
# Everything, the install included, ends well inside CTest's 900 s: past the deadline every
# wait gives up, and the cleanup (at most ~40 s) still runs.
deadline=$((started + 800))
budget_left() { local l=$((deadline - $(date +%s))); [ "$l" -gt 1 ] && echo "$l" || echo 1; }

# Run hermetically even inside a Slurm job or with SBATCH_* defaults in the environment.
while IFS= read -r v; do unset "$v" 2>/dev/null; done < <(env | sed -n 's/^\(\(SLURM\|SBATCH\|SALLOC\|SRUN\|SQUEUE\|SINFO\)_[A-Za-z0-9_]*\)=.*/\1/p')

# ---- Slurm itself -----------------------------------------------------------------------------
slurm_tools=(slurmctld slurmd sbatch sinfo scontrol scancel squeue)
missing_tools() { local t; for t in "${slurm_tools[@]}"; do command -v "$t" >/dev/null 2>&1 || echo "$t"; done; }
if [ -n "$(missing_tools)" ]; then
  [ "$(id -u)" -eq 0 ] || skip "Slurm is not installed and this is not root (apt-get install slurmctld slurmd slurm-client munge)"
  command -v apt-get >/dev/null 2>&1 || skip "Slurm is not installed and there is no apt-get"
  say "installing Debian's Slurm (slurmctld slurmd slurm-client munge)"
  export DEBIAN_FRONTEND=noninteractive
  pkgs=(slurmctld slurmd slurm-client munge)
  if ! timeout 240 apt-get install -y -qq --no-install-recommends "${pkgs[@]}" </dev/null >/tmp/pkmx-slurm-apt.$$ 2>&1; then
    { timeout 240 apt-get update -qq && timeout 240 apt-get install -y -qq --no-install-recommends "${pkgs[@]}"; } </dev/null >>/tmp/pkmx-slurm-apt.$$ 2>&1 ||
      { tail -n 5 /tmp/pkmx-slurm-apt.$$; rm -f /tmp/pkmx-slurm-apt.$$; skip "apt-get could not install Slurm"; }
  fi
  rm -f /tmp/pkmx-slurm-apt.$$
  [ -z "$(missing_tools)" ] || skip "still missing after the install: $(missing_tools | tr '\n' ' ')"
fi
[ "$(id -u)" -eq 0 ] || skip "the test cluster runs its daemons as root (SlurmUser=root); run as root"
slurm_version=$(slurmctld -V 2>/dev/null | head -n 1)

# ---- the private cluster ----------------------------------------------------------------------
# Short path: munged's socket path must fit in a sockaddr_un.
tmp=$(mktemp -d /tmp/pkmx-slurm.XXXXXX) || { say "FAIL: mktemp"; exit 1; }
chmod 755 "$tmp"
pids=()       # every daemon this script started, recorded from $! as it starts
ctld_pid=""
cleaned=0
cleanup() {
  local rc=$? pid i
  [ "$cleaned" = 1 ] && return
  cleaned=1
  trap '' INT TERM
  if [ ${#pids[@]} -gt 0 ]; then
    # Cancel what is still queued or running on this private cluster (only its own jobs exist
    # there), so no job step outlives the daemons.
    if [ -n "${ctld_pid:-}" ] && kill -0 "$ctld_pid" 2>/dev/null; then
      timeout 10 scancel --quiet --user=root >/dev/null 2>&1
      for i in $(seq 1 15); do
        [ -z "$(timeout 5 squeue -h -o %i 2>/dev/null)" ] && break
        sleep 1
      done
    fi
    for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null; done
    for i in $(seq 1 20); do
      local alive=0
      for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
      [ "$alive" = 0 ] && break
      sleep 0.5
    done
    for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null; done
    for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null; done
  fi
  rm -rf "$tmp"
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

dump_logs() {
  local f
  for f in "$tmp"/runs/*/*.shards/logs/*.log; do
    [ -s "$f" ] || continue
    echo "----- ${f#"$tmp"/} (last 30 lines)"
    tail -n 30 "$f"
  done
  for f in slurmctld slurmd munged; do
    if [ -s "$tmp/log/$f.log" ]; then
      echo "----- $f.log (last 15 lines)"; tail -n 15 "$tmp/log/$f.log"
    elif [ -s "$tmp/log/$f.out" ]; then
      echo "----- $f output (last 15 lines)"; tail -n 15 "$tmp/log/$f.out"
    fi
  done
}
fail() { say "FAIL: $*"; dump_logs; say "FAIL ($(elapsed) s)"; exit 1; }

mkdir -p "$tmp/state" "$tmp/spool" "$tmp/log" "$tmp/runs" "$tmp/bin"
read -r ctld_port slurmd_port < <(python3 -c '
import socket
a, b = socket.socket(), socket.socket()
a.bind(("127.0.0.1", 0)); b.bind(("127.0.0.1", 0))
print(a.getsockname()[1], b.getsockname()[1])') || fail "cannot pick free ports"

# Authentication: auth/none + cred/none where this Slurm still ships them (22.05 does): nothing
# to start. Otherwise munge, with a private key and socket. PKMX_SLURM_AUTH=munge forces munge.
plugin_dir=""
for d in /usr/lib/*/slurm-wlm /usr/lib/slurm-wlm /usr/lib64/slurm /usr/lib/slurm /usr/local/lib/slurm; do
  [ -f "$d/select_cons_tres.so" ] && { plugin_dir=$d; break; }
done
auth=${PKMX_SLURM_AUTH:-}
if [ -z "$auth" ]; then
  if [ -n "$plugin_dir" ] && [ -f "$plugin_dir/auth_none.so" ] && [ -f "$plugin_dir/cred_none.so" ]; then auth=none
  else auth=munge
  fi
fi
case "$auth" in
  none) auth_conf="AuthType=auth/none
CredType=cred/none" ;;
  munge)
    command -v munged >/dev/null 2>&1 || skip "this Slurm needs munge and munged is not installed (apt-get install munge)"
    mkdir -p "$tmp/munge"; chmod 700 "$tmp/munge"
    dd if=/dev/urandom of="$tmp/munge/munge.key" bs=1024 count=1 status=none || fail "cannot write a munge key"
    chmod 400 "$tmp/munge/munge.key"
    munged -F --force --key-file="$tmp/munge/munge.key" --socket="$tmp/munge/munge.socket" \
      --pid-file="$tmp/munge/munged.pid" --log-file="$tmp/log/munged.log" \
      --seed-file="$tmp/munge/munged.seed" </dev/null >"$tmp/log/munged.out" 2>&1 &
    pids+=($!)
    for i in $(seq 1 50); do [ -S "$tmp/munge/munge.socket" ] && break; sleep 0.2; done
    [ -S "$tmp/munge/munge.socket" ] || fail "munged did not open its socket"
    auth_conf="AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$tmp/munge/munge.socket" ;;
  *) fail "PKMX_SLURM_AUTH must be none or munge, not $auth" ;;
esac

cpus=$(nproc)
conf="$tmp/slurm.conf"
cat >"$conf" <<EOF
# Private single-node test cluster of tests/slurm/run_slurm_test.sh
ClusterName=pkmxtest
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
$auth_conf
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
DependencyParameters=kill_invalid_depend
MinJobAge=3600
KillWait=10
MailProg=/bin/true
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=256 State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$conf"
say "$slurm_version, auth/$auth, $cpus CPUs, ports $ctld_port/$slurmd_port, in $tmp"

daemons_started=$(date +%s)
slurmctld -D -f "$conf" </dev/null >"$tmp/log/slurmctld.out" 2>&1 &
pids+=($!)
ctld_pid=$!
slurmd -D -N localhost -f "$conf" </dev/null >"$tmp/log/slurmd.out" 2>&1 &
pids+=($!)
slurmd_pid=$!

state=""
for i in $(seq 1 120); do   # 60 s
  kill -0 "$ctld_pid" 2>/dev/null || fail "slurmctld exited"
  kill -0 "$slurmd_pid" 2>/dev/null || fail "slurmd exited"
  state=$(timeout 5 sinfo -h -n localhost -o %T 2>/dev/null | head -n 1)
  [ "$state" = idle ] && break
  sleep 0.5
done
[ "$state" = idle ] || fail "the node did not become idle within 60 s (state: '${state:-no answer}')"
say "cluster up $(($(date +%s) - daemons_started)) s after starting the daemons"

# ---- helpers ----------------------------------------------------------------------------------
job_field() { # job_field ID FIELD: FIELD of `scontrol show job -o ID`, one line per (array) job
  timeout 10 scontrol show job -o "$1" 2>/dev/null | tr ' ' '\n' | sed -n "s/^$2=//p"
}
terminal() { case "$1" in COMPLETED|FAILED|CANCELLED|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY|PREEMPTED|BOOT_FAIL|DEADLINE) return 0 ;; *) return 1 ;; esac; }
wait_done() { # wait_done ID SECONDS: until every job of ID is in a final state; prints the states
  local id=$1 limit=$2 t0 states s all
  t0=$(date +%s)
  while :; do
    states=$(job_field "$id" JobState | sort | uniq -c | awk '{printf "%s%s x%s", (NR>1?", ":""), $2, $1}')
    all=1
    for s in $(job_field "$id" JobState); do terminal "$s" || all=0; done
    if [ "$all" = 1 ] && [ -n "$states" ]; then echo "$states"; return 0; fi
    if [ $(($(date +%s) - t0)) -ge "$limit" ]; then echo "${states:-no record}"; return 1; fi
    if [ "$(date +%s)" -ge "$deadline" ]; then echo "${states:-no record}; the test's time is up"; return 1; fi
    kill -0 "$ctld_pid" 2>/dev/null && kill -0 "$slurmd_pid" 2>/dev/null || { echo "a daemon exited"; return 1; }
    sleep 1
  done
}
all_state() { # all_state ID STATE: every job of ID is in STATE
  local s n=0
  for s in $(job_field "$1" JobState); do [ "$s" = "$2" ] || return 1; n=$((n + 1)); done
  [ "$n" -gt 0 ]
}
requeue_now() { # requeue job ID, then make it eligible at once (Slurm holds a requeued job back for 2 min)
  local id=$1 i st=""
  timeout 10 scontrol requeue "$id" >/dev/null 2>&1 || { echo "scontrol requeue $id refused"; return 1; }
  for i in $(seq 1 120); do
    st=$(job_field "$id" JobState)
    [ "$st" = PENDING ] && break
    sleep 0.5
  done
  [ "$st" = PENDING ] || { echo "requeued job $id is $st, not PENDING, after 60 s"; return 1; }
  timeout 10 scontrol update JobId="$id" StartTime=now >/dev/null 2>&1 || { echo "cannot release requeued job $id"; return 1; }
}
submit_ids() { # parse "array job ID:" and "merge job ID:" lines of the submit script
  array_id=$(sed -n 's/^array job \([0-9][0-9]*\):.*/\1/p' <<<"$1")
  merge_id=$(sed -n 's/^merge job \([0-9][0-9]*\):.*/\1/p' <<<"$1")
  [ -n "$array_id" ] && [ -n "$merge_id" ]
}

# The job: the CLI tests' small job (two studies, 502 design points).
job="$tmp/small.toml"
cp "$SRC/tests/cli/small.toml" "$job" || fail "no $SRC/tests/cli/small.toml"
tasks=3

# ---- 1. the submit script without a cluster ---------------------------------------------------
out=$(timeout 60 bash "$SUBMIT" "$tmp/no-such-job.toml" --tasks $tasks --pkmx "$PKMX" 2>&1) && fail "submit accepted a missing job file"
[ "$(printf '%s\n' "$out" | wc -l)" -eq 1 ] && grep -q 'job file not found' <<<"$out" ||
  fail "submit with a missing job file should say so in one line, said: $out"
out=$(SBATCH="$tmp/bin/no-sbatch" timeout 60 bash "$SUBMIT" "$job" --tasks $tasks --pkmx "$PKMX" -o "$tmp/runs/x/x.h5" 2>&1) &&
  fail "submit succeeded without sbatch"
[ "$(printf '%s\n' "$out" | wc -l)" -eq 1 ] && grep -q 'sbatch not found' <<<"$out" ||
  fail "submit without sbatch should say so in one line, said: $out"
[ ! -e "$tmp/runs/x" ] || fail "a refused submit left files behind"
printed=$(SBATCH="$tmp/bin/no-sbatch" timeout 60 bash "$SUBMIT" "$job" --tasks $tasks --pkmx "$PKMX" -o "$tmp/runs/p/p.h5" --print) ||
  fail "submit --print failed"
for want in "#SBATCH --array=1-$tasks" "#SBATCH --requeue" "#SBATCH --open-mode=append" \
  "HDF5_USE_FILE_LOCKING=FALSE" "explore $job --shard slurm -o $tmp/runs/p/p.h5.shards/ --resume --quiet" \
  "#SBATCH --dependency=afterok:" "#SBATCH --kill-on-invalid-dep=yes" "merge \"\$run\"/shard-*-of-$tasks.h5 -o $tmp/runs/p/p.h5"; do
  grep -qF -- "$want" <<<"$printed" || fail "submit --print lacks '$want'"
done
[ ! -e "$tmp/runs/p" ] || fail "submit --print wrote files"
say "1. submit: refusals and --print ok"

# ---- 2. a 3-task array plus merge, against a single-process run -------------------------------
timeout "$(budget_left)" "$PKMX" explore "$job" -o "$tmp/single.h5" --quiet >"$tmp/log/single.log" 2>&1 || fail "single-process pkmx explore failed: $(tail -n 3 "$tmp/log/single.log")"
t0=$(date +%s)
out=$(timeout 60 bash "$SUBMIT" "$job" --tasks $tasks --pkmx "$PKMX" -o "$tmp/runs/a/result.h5" 2>&1) || fail "submit failed: $out"
printf '%s\n' "$out" | sed 's/^/    /'
submit_ids "$out" || fail "cannot read the job ids from submit's output"
states=$(wait_done "$merge_id" 240) || fail "merge job $merge_id not finished within 240 s ($states)"
all_state "$array_id" COMPLETED || fail "array job $array_id: $(wait_done "$array_id" 1)"
all_state "$merge_id" COMPLETED || fail "merge job $merge_id: $states"
for k in $(seq 1 $tasks); do
  [ -f "$tmp/runs/a/result.h5.shards/shard-$k-of-$tasks.h5" ] || fail "no shard $k of $tasks"
done
[ -f "$tmp/runs/a/result.h5" ] || fail "the merge job finished but wrote no $tmp/runs/a/result.h5"
diff=$(h5diff -r "$tmp/single.h5" "$tmp/runs/a/result.h5" 2>&1) ||
  fail "merged result differs from the single run: $(head -n 20 <<<"$diff")"
a_array=$array_id
say "2. array $array_id ($tasks tasks) + merge $merge_id: COMPLETED in $(($(date +%s) - t0)) s, h5diff -r: no differences"

# ---- 3. a failing task cancels the merge; resubmitting resumes --------------------------------
flaky="$tmp/bin/pkmx-task2-fails"
cat >"$flaky" <<EOF
#!/bin/bash
if [ "\${SLURM_ARRAY_TASK_ID:-}" = 2 ]; then echo "injected failure of task 2" >&2; exit 3; fi
exec $(printf '%q' "$PKMX") "\$@"
EOF
chmod +x "$flaky"
t0=$(date +%s)
out=$(timeout 60 bash "$SUBMIT" "$job" --tasks $tasks --pkmx "$flaky" -o "$tmp/runs/b/result.h5" 2>&1) || fail "submit failed: $out"
submit_ids "$out" || fail "cannot read the job ids from submit's output"
states=$(wait_done "$array_id" 120) || fail "array job $array_id not finished within 120 s ($states)"
[ "$(job_field "${array_id}_2" JobState)" = FAILED ] || fail "task 2 should have failed: $states"
# kill_invalid_depend: the merge job is cancelled, not left pending forever.
states=$(wait_done "$merge_id" 150) || fail "merge job $merge_id still waits after its array failed ($states): DependencyParameters=kill_invalid_depend not in effect?"
all_state "$merge_id" CANCELLED || fail "merge job $merge_id after a failed task: $states (expected CANCELLED)"
[ ! -e "$tmp/runs/b/result.h5" ] || fail "a result was written although task 2 failed"
for k in $(seq 1 $tasks); do
  [ "$k" = 2 ] || [ -f "$tmp/runs/b/result.h5.shards/shard-$k-of-$tasks.h5" ] || fail "task $k should have written its shard"
done
say "3a. task 2 failed, merge job $merge_id cancelled ($(job_field "$merge_id" Reason)) after $(($(date +%s) - t0)) s"
shard1_before=$(stat -c '%Y %s %i' "$tmp/runs/b/result.h5.shards/shard-1-of-$tasks.h5")
t0=$(date +%s)
out=$(timeout 60 bash "$SUBMIT" "$job" --tasks $tasks --pkmx "$PKMX" -o "$tmp/runs/b/result.h5" 2>&1) || fail "resubmit failed: $out"
submit_ids "$out" || fail "cannot read the job ids from submit's output"
states=$(wait_done "$merge_id" 240) || fail "merge job $merge_id not finished within 240 s ($states)"
all_state "$array_id" COMPLETED || fail "resubmitted array job $array_id: $(wait_done "$array_id" 1)"
all_state "$merge_id" COMPLETED || fail "merge job $merge_id after the resubmit: $states"
[ "$(stat -c '%Y %s %i' "$tmp/runs/b/result.h5.shards/shard-1-of-$tasks.h5")" = "$shard1_before" ] ||
  fail "the resubmit rewrote shard 1, which was already complete"
diff=$(h5diff -r "$tmp/single.h5" "$tmp/runs/b/result.h5" 2>&1) ||
  fail "resumed result differs from the single run: $(head -n 20 <<<"$diff")"
say "3b. resubmitted: array $array_id + merge $merge_id COMPLETED in $(($(date +%s) - t0)) s, shard 1 kept, h5diff -r: no differences"

# ---- 4. requeue of a finished task ------------------------------------------------------------
shard="$tmp/runs/a/result.h5.shards/shard-2-of-$tasks.h5"
cp "$shard" "$tmp/shard-2.before"
a_task2="${a_array}_2"
t0=$(date +%s)
msg=$(requeue_now "$a_task2") || fail "$msg"
states=$(wait_done "$a_task2" 120) || fail "requeued task $a_task2 not finished within 120 s ($states)"
all_state "$a_task2" COMPLETED || fail "requeued task $a_task2: $states"
[ "$(job_field "$a_task2" Restarts)" -ge 1 ] 2>/dev/null || fail "task $a_task2 was not requeued"
cmp -s "$tmp/shard-2.before" "$shard" || fail "the requeued task changed its finished shard"
grep -q "restart 1" "$tmp/runs/a/result.h5.shards/logs/shard-2-of-$tasks.log" ||
  fail "the requeued run did not append to its log"
say "4. requeued finished task $a_task2: COMPLETED again in $(($(date +%s) - t0)) s, shard unchanged, log appended"

# ---- 5. a task requeued while it runs (as at preemption) continues from its checkpoint --------
# The same job on a finer offset grid (275,686 design points, a few seconds per shard).
big="$tmp/big.toml"
sed 's/^offsets = { min = -0.5, max = 0.5, step = 0.25 }$/offsets = { min = -0.5, max = 0.5, step = 0.025 }/' "$job" >"$big"
cmp -s "$job" "$big" && fail "cannot refine the offset grid of tests/cli/small.toml (its offsets line changed?)"
t0=$(date +%s)
timeout "$(budget_left)" "$PKMX" explore "$big" -o "$tmp/big-single.h5" --quiet >"$tmp/log/big-single.log" 2>&1 ||
  fail "single-process pkmx explore of the finer job failed: $(tail -n 3 "$tmp/log/big-single.log")"
single_s=$(($(date +%s) - t0))
t0=$(date +%s)
out=$(timeout 60 bash "$SUBMIT" "$big" --tasks $tasks --pkmx "$PKMX" -o "$tmp/runs/c/result.h5" 2>&1) || fail "submit failed: $out"
submit_ids "$out" || fail "cannot read the job ids from submit's output"
shards="$tmp/runs/c/result.h5.shards"
ckpt="$shards/shard-1-of-$tasks.h5.ckpt"
st=""
ckpt_size() { stat -c %s "$ckpt" 2>/dev/null || echo 0; }
for _ in $(seq 1 600); do   # 120 s: until task 1 runs and has checkpointed a block (> 64 KiB)
  st=$(job_field "${array_id}_1" JobState)
  [ "$st" = RUNNING ] && [ "$(ckpt_size)" -gt 65536 ] && break
  terminal "$st" && fail "task ${array_id}_1 ended ($st) before it could be requeued mid-run"
  [ "$(date +%s)" -lt "$deadline" ] || fail "the test's time is up while waiting for task ${array_id}_1 to run"
  sleep 0.2
done
[ "$st" = RUNNING ] && [ "$(ckpt_size)" -gt 65536 ] || fail "task ${array_id}_1 never ran with a checkpoint within 120 s ($st)"
msg=$(requeue_now "${array_id}_1") || fail "$msg"
states=$(wait_done "$merge_id" 300) || fail "merge job $merge_id not finished within 300 s of the requeue ($states)"
all_state "$array_id" COMPLETED || fail "array job $array_id after the requeue: $(wait_done "$array_id" 1)"
all_state "$merge_id" COMPLETED || fail "merge job $merge_id after the requeue: $states"
[ "$(job_field "${array_id}_1" Restarts)" -ge 1 ] 2>/dev/null || fail "task ${array_id}_1 was not requeued"
log1="$shards/logs/shard-1-of-$tasks.log"
grep -q "restart 1" "$log1" || fail "the requeued task did not run again (or did not append to its log)"
grep -qi "interrupt\|signal" "$log1" || fail "task 1's log shows no interrupted first run: the requeue came too late?"
[ ! -e "$ckpt" ] || fail "the finished task left its checkpoint $ckpt"
diff=$(h5diff -r "$tmp/big-single.h5" "$tmp/runs/c/result.h5" 2>&1) ||
  fail "the result of the requeued run differs from the single run: $(head -n 20 <<<"$diff")"
say "5. task ${array_id}_1 requeued mid-run, resumed from its checkpoint; array + merge COMPLETED in $(($(date +%s) - t0)) s (single run ${single_s} s), h5diff -r: no differences"

say "PASS ($(elapsed) s)"
