#!/bin/bash
#SBATCH --job-name=tricut-render
#SBATCH --output=examples/slurm/logs/render-%A_%a.out
#SBATCH --cpus-per-task=2
#SBATCH --array=0-3
# Written by `tricut plan --slurm`; submit.sh chains prepare -> render -> merge.
set -euo pipefail
TRICUT="${TRICUT:-tricut}"
threads="${SLURM_CPUS_PER_TASK:-2}"
task="${SLURM_ARRAY_TASK_ID:?render.sbatch runs as a task of a job array (or set SLURM_ARRAY_TASK_ID)}"
window="$(sed -n "$((task + 1))p" examples/slurm/windows.txt)"
if [ -z "$window" ]; then
  echo "render.sbatch: task $task has no line in examples/slurm/windows.txt" >&2
  exit 1
fi
"$TRICUT" render scenes/cornell.toml --method reference --threads "$threads" --prepared examples/slurm/prepare.bin --crop "$window" -q \
  -o examples/slurm/parts/window-"$task".exr --stats examples/slurm/parts/window-"$task".json
