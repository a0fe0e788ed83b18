#!/usr/bin/env bash
# 10,000 runs of geoloop on a Slurm cluster: 100 array tasks, each one shard of the same sweep.
# Slurm's own scheduler distributes the tasks; each task writes its own results file, and
# `geoloop report` reads them all (concatenated shards equal the unsharded sweep).
#
#   sbatch deploy/slurm_sweep.sh
#
# 2 scenes x 1,667 draws x 3 strategies = 10,002 runs; each task runs about 100 of them.
#SBATCH --job-name=geoloop-sweep
#SBATCH --array=0-99
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=logs/sweep-%A_%a.log
set -euo pipefail
# The release binary and the scenes folder, side by side on a shared file system.
cd "${GEOLOOP_DIR:-$SLURM_SUBMIT_DIR}"
mkdir -p results logs
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
# No --shard: geoloop reads SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT.
# A task that is requeued or resubmitted resumes: runs already in its file are skipped.
./geoloop sweep scenes/sphere_square30.toml scenes/plate_saddle.toml \
  --runs 1667 --seed 1 --jobs "${SLURM_CPUS_PER_TASK:-2}" --quiet \
  --out "results/sweep-${SLURM_ARRAY_TASK_ID}.jsonl"
# After the array: ./geoloop report results/sweep-*.jsonl --out report/
