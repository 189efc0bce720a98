#!/usr/bin/env bash
# Keep the training campaigns' progress in git while they run, for machines that may go away mid-run:
# every INTERVAL seconds, pack each plan (`campaign --pack`: final models, or the latest checkpoint of an
# unfinished run, into the plan's pack_folder) and commit the pack folders alone (other changes in the work
# tree stay uncommitted). Run it from the repository root, beside the campaigns:
#   nohup setsid scripts/pack_and_commit.sh 2400 campaigns/tj.yml campaigns/rware.yml > /dev/null 2>&1 &
#   scripts/pack_and_commit.sh 0 campaigns/tj.yml campaigns/rware.yml      # once, now (before a session stops)
set -uo pipefail
cd "$(dirname "$0")/.."
interval=${1:?usage: scripts/pack_and_commit.sh INTERVAL_SECONDS PLAN.yml [PLAN.yml ...]}
shift
[ $# -gt 0 ] || { echo "usage: scripts/pack_and_commit.sh INTERVAL_SECONDS PLAN.yml [PLAN.yml ...]" >&2; exit 2; }
folders=()
for plan in "$@"; do
    folder=$(python -c "import sys; from bepal_zoo.campaign_plan import read_plan; print(read_plan(sys.argv[1]).pack_folder or '')" "$plan") || exit 2
    [ -n "$folder" ] || { echo "$plan has no pack_folder" >&2; exit 2; }
    folders+=("$folder")
done
while true; do
    [ "$interval" -gt 0 ] && sleep "$interval"
    for plan in "$@"; do
        nice -n 10 python -m bepal_zoo.campaign "$plan" --pack > /dev/null || echo "$(date -u +%FT%TZ) $plan: pack failed" >&2
    done
    git add -A -- "${folders[@]}"
    if ! git diff --cached --quiet -- "${folders[@]}"; then
        names=$(for plan in "$@"; do basename "$plan" .yml; done | paste -sd, | sed 's/,/, /g')
        git commit -q -m "campaigns $names: the runs' latest checkpoints and finished models packed" -- "${folders[@]}" \
            && echo "$(date -u +%FT%TZ) committed ${folders[*]}"
    fi
    [ "$interval" -gt 0 ] || break
done
