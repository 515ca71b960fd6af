#!/bin/bash
#SBATCH --job-name=tricut-prepare
#SBATCH --output=examples/slurm/logs/prepare-%j.out
#SBATCH --cpus-per-task=2
# Written by `tricut plan --slurm`; submit.sh chains prepare -> render -> merge.
set -euo pipefail
TRICUT="${TRICUT:-tricut}"
threads="${SLURM_CPUS_PER_TASK:-2}"
"$TRICUT" prepare scenes/cornell.toml --method reference --threads "$threads" -o examples/slurm/prepare.bin --stats examples/slurm/parts/prepare.json
