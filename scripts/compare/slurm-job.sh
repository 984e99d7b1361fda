#!/bin/bash
# One job of `zoo compare --slurm` (a run's training, a PBT member, an evaluation, or the report):
# zoo writes this file to OUT/slurm/job.sh at every submission and gives it the zoo command line
# to run as its arguments. Every job is submitted with --requeue and --signal=B:USR1@300.
#
# Stopping: on SIGTERM (scancel, scontrol requeue, preemption) zoo finishes its iteration, writes a
# checkpoint and exits with 143; a requeued job resumes from there (the same command line starts
# and resumes a run). Slurm sends SIGUSR1 to this script 300 s before the time limit: the script
# then stops zoo the same way and requeues its own job, so a run longer than the time limit goes on
# in a new allocation instead of ending as TIMEOUT. A finished job exits 0.
set -uo pipefail
echo "zoo-compare: job ${SLURM_JOB_ID:-?} (array ${SLURM_ARRAY_JOB_ID:--} task ${SLURM_ARRAY_TASK_ID:--}), restart ${SLURM_RESTART_COUNT:-0}, on $(hostname), $(date -u +%FT%TZ): $*"

child=""
requeue=0
# The time-limit warning: stop zoo (it checkpoints), then requeue this job.
trap 'requeue=1; [ -z "$child" ] || kill -TERM "$child" 2>/dev/null' USR1
# The job is being cancelled or requeued: Slurm sends SIGTERM to zoo itself too; wait for it.
trap 'echo "zoo-compare: SIGTERM, waiting for zoo to checkpoint"' TERM

"$@" &
child=$!
[ "$requeue" = 0 ] || kill -TERM "$child" 2>/dev/null # the warning came before zoo started
# `wait` returns early when a trapped signal arrives: wait until zoo has really exited.
while kill -0 "$child" 2>/dev/null; do wait "$child"; done
wait "$child"
status=$?
echo "zoo-compare: zoo exited with $status, $(date -u +%FT%TZ)"
if [ "$requeue" = 1 ] && [ "$status" -ne 0 ]; then
  job="${SLURM_JOB_ID:?}"
  [ -z "${SLURM_ARRAY_JOB_ID:-}" ] || job="${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}"
  echo "zoo-compare: time limit near: requeueing $job"
  scontrol requeue "$job"
fi
exit "$status"
