#!/usr/bin/env bash
# Start, stop and list the campaigns in progress, each from a frozen copy of the commit it trains from.
# campaigns/in-progress.txt names them, one per line: PLAN COMMIT JOBS.
#   scripts/campaigns.sh start    # each plan: its frozen worktree (made if missing), its packed runs restored from
#                                 # this checkout, its driver in the background; then the pack loop (every 40 min)
#   scripts/campaigns.sh stop     # the pack loop stopped, the drivers SIGTERMed (each run checkpoints its current
#                                 # step and stays unfinished), then one last pack, committed
#   scripts/campaigns.sh status   # which drivers run, and each plan's status table
# The frozen copies go to $BEPAL_FROZEN (default: a folder frozen/ beside this checkout), the drivers' logs to
# $BEPAL_DRIVER_LOGS (default ~/bepal-runs/drivers). Run it from a checkout where the README's install was done.
set -uo pipefail
cd "$(dirname "$0")/.."
root=$PWD
frozen_root=${BEPAL_FROZEN:-$(dirname "$root")/frozen}
logs=${BEPAL_DRIVER_LOGS:-$HOME/bepal-runs/drivers}
list=${BEPAL_IN_PROGRESS:-campaigns/in-progress.txt}
pack_every=${BEPAL_PACK_EVERY:-2400}

plans=() commits=() jobs=()
while read -r plan commit njobs _; do
    [[ -z "$plan" || "$plan" == \#* ]] && continue
    [ -f "$plan" ] || { echo "$list: no plan file $plan" >&2; exit 2; }
    git rev-parse -q --verify "$commit^{commit}" > /dev/null || { echo "$list: $plan: no commit $commit here" >&2; exit 2; }
    plans+=("$plan") commits+=("$(git rev-parse "$commit^{commit}")") jobs+=("${njobs:-1}")
done < "$list"

driver_pids() { pgrep -f "bepal_zoo\.campaign $1 --jobs" || true; }

worktree_of() {  # a worktree other than this checkout checked out at commit $1, made if there is none
    local found
    found=$(git worktree list --porcelain |
        awk -v c="$1" -v r="$root" '/^worktree /{w=substr($0, 10)} /^HEAD /{if ($2 == c && w != r) print w}' | head -1)
    if [ -z "$found" ]; then
        found=$frozen_root/${1:0:7}
        mkdir -p "$frozen_root"
        git worktree prune
        git worktree add -q --detach "$found" "$1" >&2 || return 1
    fi
    echo "$found"
}

case "${1:-}" in
start)
    mkdir -p "$logs"
    for i in "${!plans[@]}"; do
        plan=${plans[$i]}
        if [ -n "$(driver_pids "$plan")" ]; then
            echo "$plan: its driver runs already"
            continue
        fi
        tree=$(worktree_of "${commits[$i]}") || exit 1
        # restore from this checkout's packs first: the frozen copy's own pack folder is as old as its commit
        python -m bepal_zoo.campaign "$plan" --status > /dev/null || exit 1
        (cd "$tree" && PYTHONPATH=$tree:$tree/envs exec nohup setsid python -m bepal_zoo.campaign "$plan" \
            --jobs "${jobs[$i]}" --report-every 900 >> "$logs/$(basename "$plan" .yml).log" 2>&1 < /dev/null) &
        echo "$plan: started from ${commits[$i]:0:7} in $tree (log: $logs/$(basename "$plan" .yml).log)"
    done
    if pgrep -f "$root/scripts/pack_and_commit\.sh" > /dev/null; then
        echo "the pack loop runs already"
    else  # started by its full path, so that stop finds this checkout's loop alone
        nohup setsid "$root/scripts/pack_and_commit.sh" "$pack_every" "${plans[@]}" >> "$logs/autopack.log" 2>&1 < /dev/null &
        echo "the pack loop: every ${pack_every} s (log: $logs/autopack.log)"
    fi
    ;;
stop)
    pkill -f "$root/scripts/pack_and_commit\.sh" || true
    pids=()
    for plan in "${plans[@]}"; do
        for pid in $(driver_pids "$plan"); do
            kill -TERM "$pid" && pids+=("$pid")
        done
    done
    for _ in $(seq 600); do  # the drivers wait for their runs' interrupt checkpoints
        alive=0
        for pid in "${pids[@]}"; do kill -0 "$pid" 2> /dev/null && alive=1; done
        [ "$alive" = 0 ] && break
        sleep 1
    done
    [ "$alive" = 0 ] || { echo "drivers still running after 10 minutes: ${pids[*]}" >&2; exit 1; }
    echo "stopped ${#pids[@]} drivers"
    scripts/pack_and_commit.sh 0 "${plans[@]}"
    ;;
status)
    for plan in "${plans[@]}"; do
        echo "$plan: driver $(driver_pids "$plan" | paste -sd, | sed 's/^$/not running/')"
        python -m bepal_zoo.campaign "$plan" --status | sed -n '/^|/p'
    done
    ;;
*)
    echo "usage: scripts/campaigns.sh start|stop|status (the campaigns of $list)" >&2
    exit 2
    ;;
esac
