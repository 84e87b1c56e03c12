#!/usr/bin/env bash
# The look-at benchmark as a Slurm job array: task K of N runs shard K/N of the plan into
# $MSVS_LOOKAT_OUT/shard-K, then the last task to finish does not merge (the merge is a step of its
# own, after the array: see docs/bench-lookat.md).
#
#   sbatch --array=1-32 scripts/slurm/bench-lookat.sbatch            # the full benchmark, 32 shards
#   MSVS_LOOKAT_ARGS="--quick" sbatch --array=1-4 ...                  # the quick slice
#   msvs-lab bench merge out/lookat/shard-* --out docs/bench-lookat    # once every task is done
#
# Environment: MSVS_LAB (msvs-lab, default build/release/tools/lab/msvs-lab under the submit
# directory), MSVS_LOOKAT_OUT (default out/lookat), MSVS_LOOKAT_ARGS (extra `bench lookat` options).
#SBATCH --job-name=msvs-lookat
#SBATCH --cpus-per-task=1
#SBATCH --output=lookat-%A_%a.log
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"
lab=${MSVS_LAB:-build/release/tools/lab/msvs-lab}
out=${MSVS_LOOKAT_OUT:-out/lookat}
k=${SLURM_ARRAY_TASK_ID:?run as a job array (sbatch --array=1-N)}
n=${SLURM_ARRAY_TASK_COUNT:?run as a job array (sbatch --array=1-N)}
# shellcheck disable=SC2086
exec "$lab" bench lookat --shard "$k/$n" --threads "${SLURM_CPUS_PER_TASK:-1}" --quiet ${MSVS_LOOKAT_ARGS:-} \
  --out "$out/shard-$k"
