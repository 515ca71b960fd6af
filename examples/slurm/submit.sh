#!/bin/sh
# Written by `tricut plan --slurm`: submits prepare, then the 4 windows as a job array
# once it succeeded, then merge once every window succeeded.
set -eu
prepare=$(sbatch --parsable examples/slurm/prepare.sbatch)
render=$(sbatch --parsable --dependency=afterok:"${prepare%%;*}" examples/slurm/render.sbatch)
merge=$(sbatch --parsable --dependency=afterok:"${render%%;*}" examples/slurm/merge.sbatch)
echo "prepare ${prepare%%;*}, render ${render%%;*} (array 0-3), merge ${merge%%;*}"
