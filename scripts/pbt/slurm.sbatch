#!/bin/bash
# A PBT population as a Slurm job array: one array task = one member (SLURM_ARRAY_TASK_ID = K).
# The members share nothing but the workspace folder, which must be on a filesystem every node
# sees (NFS, Lustre, ...). A requeued or resubmitted task resumes its member's last checkpoint:
# the command line is the same for a fresh start and a restart. tests/slurm.rs runs this file on
# a one-node Slurm cluster (array, requeue, time-limit warning).
#
#   sbatch --array=0-7 scripts/pbt/slurm.sbatch      # 8 members (--array=0-7%4: 4 at a time)
#   zoo pbt --report "$WORKSPACE"                       # table + report.csv + plot, any time
#
# What you change, as environment variables when you submit (sbatch passes your environment to
# the job), e.g. `WORKSPACE=/shared/pbt STEPS=200000000 sbatch --array=0-7 slurm.sbatch`:
#   WORKSPACE   the shared workspace folder                        [$HOME/pbt/$ALGO-$ENV]
#   ZOO         the zoo binary                                      [zoo, on PATH]
#   ALGO, ENV   algorithm and env                                   [ppo, bimanual-catch-sa]
#   POPULATION  number of members: the array must be 0-(POPULATION-1)   [8]
#   STEPS       env steps per member                                [1000000000]
#   SEED        population seed; member K trains with seed SEED*1000+K  [1]
#   THREADS     threads per member                                  [the task's --cpus-per-task]
#   ZOO_ARGS    more `zoo train` arguments for every member, e.g. "--config my.toml --set pbt.interval_steps=5000000"
#   ZOO_ARGS_K  more arguments for member K only, e.g. ZOO_ARGS_3="--set ppo.lr=0.001"
# The scheduler's side, by sbatch's own variables or options (both override the #SBATCH lines):
#   SBATCH_PARTITION / --partition     SBATCH_TIMELIMIT / --time     SBATCH_ARRAY_INX / --array
#   --cpus-per-task, --mem, --output, --signal.
#
# Stopping: on SIGTERM (scancel, scontrol requeue, preemption, the time limit itself) zoo finishes
# its iteration, writes a checkpoint and exits with 143; a requeued task resumes from there.
# Slurm sends SIGUSR1 to this script 300 s before the time limit (the --signal line below; Slurm
# may send it up to 60 s earlier): the script then stops zoo the same way and requeues its own
# task, so a member longer than the time limit continues in a new allocation instead of ending as
# TIMEOUT. Keep that margin above one training iteration. A finished member exits 0.
#
#SBATCH --job-name=zoo-pbt
#SBATCH --array=0-7
#SBATCH --cpus-per-task=16
#SBATCH --mem=32G
#SBATCH --time=24:00:00
#SBATCH --signal=B:USR1@300
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=zoo-pbt-%A_%a.out

set -uo pipefail
set -f # ZOO_ARGS are split into words, never expanded as file patterns
ZOO=${ZOO:-zoo}
ALGO=${ALGO:-ppo}
ENV=${ENV:-bimanual-catch-sa}
WORKSPACE=${WORKSPACE:-$HOME/pbt/$ALGO-$ENV}
POPULATION=${POPULATION:-8}
STEPS=${STEPS:-1000000000}
SEED=${SEED:-1}
THREADS=${THREADS:-${SLURM_CPUS_PER_TASK:-1}}
K=${SLURM_ARRAY_TASK_ID:?run as a job array: sbatch --array=0-$((POPULATION - 1)) $0}
member_args_var="ZOO_ARGS_$K"
echo "zoo-pbt: member $K of $POPULATION, array job ${SLURM_ARRAY_JOB_ID:-?} task $K, job ${SLURM_JOB_ID:-?}, restart ${SLURM_RESTART_COUNT:-0}, on $(hostname), $(date -u +%FT%TZ)"

member=""
requeue=0
# The time-limit warning: stop zoo (it checkpoints), then requeue this task.
trap 'requeue=1; [ -z "$member" ] || kill -TERM "$member" 2>/dev/null' USR1
# The job is being cancelled or requeued: Slurm sends SIGTERM to zoo itself too; wait for it.
trap 'echo "zoo-pbt: member $K: SIGTERM, waiting for zoo to checkpoint"' TERM

# shellcheck disable=SC2086 # word splitting of ZOO_ARGS is intended
# (ZOO_ARGS come last, so their --set keys override the script's, train.steps included.)
"$ZOO" train --algo "$ALGO" --env "$ENV" --seed $((SEED * 1000 + K)) --set train.steps="$STEPS" \
  --set train.threads="$THREADS" --set pbt.population="$POPULATION" \
  --pbt-workspace "$WORKSPACE" --pbt-member "$K" ${ZOO_ARGS:-} ${!member_args_var:-} &
member=$!
[ "$requeue" = 0 ] || kill -TERM "$member" 2>/dev/null # the warning came before zoo started
# `wait` returns early when a trapped signal arrives: wait until zoo has really exited.
while kill -0 "$member" 2>/dev/null; do wait "$member"; done
wait "$member"
status=$?
echo "zoo-pbt: member $K: zoo exited with $status, $(date -u +%FT%TZ)"
if [ "$requeue" = 1 ] && [ "$status" -ne 0 ]; then
  task="${SLURM_ARRAY_JOB_ID}_$K"
  echo "zoo-pbt: member $K: time limit near: requeueing $task"
  scontrol requeue "$task"
fi
exit "$status"
