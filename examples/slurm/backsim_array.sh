#!/usr/bin/env bash
# metafab backsim as a Slurm job array: one shard of the (field, wavelength) cases per array
# task, then a merge job that starts when every task has succeeded (afterok) and writes the
# DIR/backsim/ the unsharded `metafab backsim` writes (mtf.json byte for byte).
#
# Submit from the login node (the design, and the masks if any, already in DIR):
#   examples/slurm/backsim_array.sh submit RECIPE DIR N [extra backsim flags...]
# which runs
#   sbatch --array=0-(N-1) backsim_array.sh shard RECIPE DIR N ...   (task ID -> shard ID+1/N)
#   sbatch --dependency=afterok:<array job> backsim_array.sh merge RECIPE DIR N ...
# N must not exceed the recipe's fields x wavelengths. Environment: METAFAB (the binary,
# default `metafab`; every task must run the same build: merge refuses partials of another).
# Extra flags (`--ideal 7`, `--object-distance-mm 20`, `--pdk P`) go to every shard; merge
# reads the folder they chose from the partials.
#
# The task arithmetic is `shard_of`: array task ID (0-based) of N -> `--shard ID+1/N` (shards
# count from 1). Source this file to call it without running anything (the tests do).
#
#SBATCH --job-name=metafab-backsim
#SBATCH --cpus-per-task=8
#SBATCH --time=02:00:00
#SBATCH --output=metafab-backsim-%A_%a.out

# shard_of ID N: the `--shard` value of 0-based array task ID among N tasks ("ID+1/N");
# fails (status 2, a message on stderr) unless ID and N are whole numbers with 0 <= ID < N.
shard_of() {
    local id="${1-}" n="${2-}"
    if ! [[ "$id" =~ ^[0-9]+$ && "$n" =~ ^[0-9]+$ ]] || ((10#$n < 1 || 10#$id >= 10#$n)); then
        echo "shard_of: task ${id@Q} of ${n@Q}: allowed: whole numbers with 0 <= ID < N" >&2
        return 2
    fi
    echo "$((10#$id + 1))/$((10#$n))"
}

main() {
    set -euo pipefail
    local mode="${1-}"
    if [[ $# -lt 4 ]]; then
        echo "usage: $0 submit|shard|merge RECIPE DIR N [backsim flags...]" >&2
        exit 2
    fi
    local recipe="$2" dir="$3" n="$4"
    shift 4
    local metafab="${METAFAB:-metafab}"
    case "$mode" in
        submit)
            local array_job
            array_job=$(sbatch --parsable --array="0-$((n - 1))" "$0" shard "$recipe" "$dir" "$n" "$@")
            sbatch --parsable --dependency="afterok:${array_job%%;*}" --job-name=metafab-merge \
                "$0" merge "$recipe" "$dir" "$n" "$@"
            ;;
        shard)
            local s
            s=$(shard_of "${SLURM_ARRAY_TASK_ID:?not an array task}" "$n")
            exec "$metafab" backsim "$recipe" --out "$dir" --quiet --shard "$s" "$@"
            ;;
        merge)
            # The shards of this N of every backsim folder variant the flags chose (one).
            local parts=("$dir"/backsim*_shards/shard-*-of-"$n")
            exec "$metafab" merge "${parts[@]}"
            ;;
        *)
            echo "$0: mode ${mode@Q}: allowed: submit, shard, merge" >&2
            exit 2
            ;;
    esac
}

# Run only when executed (sbatch, or by hand), not when sourced.
if [[ "${BASH_SOURCE[0]}" == "$0" ]]; then
    main "$@"
fi
