#!/usr/bin/env bash
# One task of a Slurm job array: shard $SLURM_ARRAY_TASK_ID of COUNT of one stage of a bake.
#
#   stage.sh STAGE COUNT SCENE SHARD_DIR [relight bake options…]
#
# STAGE is direct, layout (run as a one-task array: the cells, laid out once into
# SHARD_DIR/cells.layout for every bounce shard) or bounce; the options (--atlas-size, --bounces, …) must be the same for
# every task and stage of one bake (merge refuses a mixed set). RELIGHT names the binary
# (default: relight on PATH). submit.sh submits these.
set -euo pipefail
stage="$1" count="$2" scene="$3" shard_dir="$4"
shift 4
: "${SLURM_ARRAY_TASK_ID:?stage.sh runs as a task of a Slurm job array (sbatch --array)}"
exec "${RELIGHT:-relight}" bake "$scene" --shard "$SLURM_ARRAY_TASK_ID/$count" \
  --stage "$stage" -o "$shard_dir" "$@"
