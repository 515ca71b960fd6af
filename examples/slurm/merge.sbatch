#!/bin/bash
#SBATCH --job-name=tricut-merge
#SBATCH --output=examples/slurm/logs/merge-%j.out
#SBATCH --cpus-per-task=2
# Written by `tricut plan --slurm`; submit.sh chains prepare -> render -> merge.
set -euo pipefail
TRICUT="${TRICUT:-tricut}"
threads="${SLURM_CPUS_PER_TASK:-2}"
"$TRICUT" merge -o examples/slurm/cornell.exr --stats examples/slurm/cornell.json \
  examples/slurm/parts/window-0.exr \
  examples/slurm/parts/window-1.exr \
  examples/slurm/parts/window-2.exr \
  examples/slurm/parts/window-3.exr \
  examples/slurm/parts/prepare.json examples/slurm/parts/window-0.json examples/slurm/parts/window-1.json examples/slurm/parts/window-2.json examples/slurm/parts/window-3.json
