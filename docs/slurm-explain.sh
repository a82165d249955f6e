#!/bin/bash
# An explain on a Slurm cluster: one MPI rank per node, each with all the node's cores as threads; the
# output and the model's runs (the work folder) on the shared file system, so that a rerun resumes.
#
#   sbatch docs/slurm-explain.sh RECORDING MODEL OUT [explain options...]
#
# Choose --nodes up to the largest batch of the explain (the packings times the materials, plus the
# modules tried: 19 for 12 packings, one material and seven modules); see docs/cluster.md.
#SBATCH --job-name=ct-dic-explain
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=32
#SBATCH --time=04:00:00
#SBATCH --output=ct-dic-explain-%j.log
set -euo pipefail
if [ "$#" -lt 3 ]; then
  echo "usage: sbatch $0 RECORDING MODEL OUT [explain options...]" >&2
  exit 2
fi
recording=$1 model=$2 out=$3
shift 3
ct_dic=${CT_DIC:-ct-dic}

# OpenMP threads sleep while they wait, and each rank may use every core Slurm gave its task.
export OMP_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
export OMP_WAIT_POLICY=passive

# Open MPI reads the allocation from Slurm; --bind-to none leaves each rank's threads free to use all
# of its cores (Open MPI would otherwise bind a rank to one core or one socket).
# With a Slurm built with PMIx, `srun --mpi=pmix --cpu-bind=none "$ct_dic" ...` does the same.
mpirun -np "${SLURM_NTASKS}" --map-by node --bind-to none \
  "$ct_dic" --threads "${OMP_NUM_THREADS}" explain --recording "$recording" --model "$model" \
  -o "$out" --work "$out/work" "$@"
