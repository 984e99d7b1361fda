#!/bin/bash
# A PBT population as a Slurm job array: one array task = one member (SLURM_ARRAY_TASK_ID = K).
# The members share nothing but the workspace folder, which must be on a filesystem every node
# sees (NFS, Lustre, ...). A requeued or resubmitted task resumes its member's last checkpoint:
# the command line is the same for a fresh start and a restart.
#
#   sbatch --array=0-7 scripts/pbt/slurm.sbatch          # 8 members
#   zoo pbt --report "$WORKSPACE"                           # table + report.csv + plot, any time
#
#SBATCH --job-name=zoo-pbt
#SBATCH --array=0-7
#SBATCH --cpus-per-task=16
#SBATCH --mem=32G
#SBATCH --time=24:00:00
#SBATCH --requeue
#SBATCH --output=zoo-pbt-%A_%a.out

set -euo pipefail
WORKSPACE=${WORKSPACE:-$HOME/pbt/happo-catch}   # shared folder
ALGO=${ALGO:-ppo}
ENV=${ENV:-bimanual-catch-sa}
POPULATION=${POPULATION:-8}                      # keep equal to the array size
STEPS=${STEPS:-1000000000}                       # env steps per member
SEED=${SEED:-1}                                  # population seed
K=${SLURM_ARRAY_TASK_ID:?run as a job array}

# Each member's seed differs; any function of (SEED, K) will do.
exec zoo train --algo "$ALGO" --env "$ENV" --steps "$STEPS" --seed $((SEED * 1000 + K)) \
  --set train.threads="${SLURM_CPUS_PER_TASK}" \
  --set pbt.population="$POPULATION" \
  --pbt-workspace "$WORKSPACE" --pbt-member "$K"
