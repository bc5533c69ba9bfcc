#!/usr/bin/env bash
# Runs the scenes to watch (README, "Scenes to watch") with simulate, writing about FRAMES
# particle frames per scene (simulate --every=K --frames=DIR), and renders them to PNG
# (and to MP4 where ffmpeg is installed) with scripts/render_frames.py.
#
#   scripts/watch.sh                     all five scenes, into build/watch/<scene>/
#   scripts/watch.sh dam_break           one scene (a name in scenes/ or a path to a .toml)
#   scripts/watch.sh --list              the scenes it knows
#
# Environment: SIMULATE (the simulate binary; default: build it with the release preset
# into build/release), VARIANT (default avx2-mls), OUT (default build/watch), FRAMES
# (default 60), THREADS (simulate --threads, default 0 = all cores), RENDER_ARGS (more
# render_frames.py options, e.g. "--view=side --gif"). simulate runs under nice, so other
# work on the machine is not starved. Each scene's folder holds frames/ (the CSVs),
# png/ (one image per frame), simulate.log and report.json (simulate --report).
# RESULTS=DIR also copies a few frames per scene (keep_of below; at the default FRAMES) to
# DIR/<scene>_<step>.png: `RESULTS=results/scenes scripts/watch.sh` re-makes the committed ones.
set -euo pipefail
cd "$(dirname "$0")/.."

ALL=(jello_drop snowball_wall sand_column dam_break sphere_through_sand)
PY=${PY:-/usr/bin/python3}
VARIANT=${VARIANT:-avx2-mls}
OUT=${OUT:-build/watch}
FRAMES=${FRAMES:-60}
THREADS=${THREADS:-0}

if [ "${1:-}" = "--list" ]; then
  printf '%s\n' "${ALL[@]}"
  exit 0
fi
if [ "${1:-}" = "--help" ] || [ "${1:-}" = "-h" ]; then
  sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'
  exit 0
fi

# How each scene is best seen (the rest of render_frames' defaults fit them all).
view_of() {
  case "$1" in
    dam_break) echo "--azim=-70" ;;
    snowball_wall) echo "--azim=-35" ;;
    sphere_through_sand) echo "--azim=-75 --elev=30" ;;
    *) echo "" ;;
  esac
}

# The frames results/scenes keeps (steps; frames exist at multiples of steps / FRAMES).
keep_of() {
  case "$1" in
    jello_drop) echo "1045 1430 2805" ;;
    snowball_wall) echo "650 1250 3000" ;;
    sand_column) echo "330 990 1980" ;;
    dam_break) echo "660 1254 2838" ;;
    sphere_through_sand) echo "330 990 1980" ;;
    *) echo "" ;;
  esac
}

scenes=("$@")
[ ${#scenes[@]} -eq 0 ] && scenes=("${ALL[@]}")
files=()
for s in "${scenes[@]}"; do
  f=$s
  [ -f "$f" ] || f=scenes/$s.toml
  if [ ! -f "$f" ]; then
    echo "watch: no scene '$s' (neither a file nor scenes/$s.toml; known: ${ALL[*]})" >&2
    exit 2
  fi
  files+=("$f")
done

if [ -z "${SIMULATE:-}" ]; then
  cmake --preset release >/dev/null
  nice cmake --build --preset release --target simulate >&2
  SIMULATE=build/release/bench/simulate
fi
[ -x "$SIMULATE" ] || { echo "watch: SIMULATE=$SIMULATE is not an executable" >&2; exit 2; }

for f in "${files[@]}"; do
  name=$(basename "$f" .toml)
  dir=$OUT/$name
  steps=$("$PY" -c 'import sys, tomllib; print(tomllib.load(open(sys.argv[1], "rb")).get("time", {}).get("steps", 1))' "$f")
  every=$(( steps / FRAMES > 0 ? steps / FRAMES : 1 ))
  rm -rf "$dir/frames" "$dir/png"
  mkdir -p "$dir/frames"
  echo "watch: $name: $steps steps, a frame every $every, variant $VARIANT -> $dir" >&2
  start=$(date +%s)
  if ! nice "$SIMULATE" "$f" --variant="$VARIANT" --threads="$THREADS" --every="$every" --frames="$dir/frames" \
      --report="$dir/report.json" 2>"$dir/simulate.log"; then
    tail -5 "$dir/simulate.log" >&2
    echo "watch: $name: simulate failed (log: $dir/simulate.log)" >&2
    exit 1
  fi
  grep -i warning "$dir/simulate.log" >&2 || true
  echo "watch: $name: simulated in $(( $(date +%s) - start )) s" >&2
  # shellcheck disable=SC2046,SC2086
  "$PY" scripts/render_frames.py "$dir/frames" --scene="$f" --out="$dir/png" --quiet $(view_of "$name") ${RENDER_ARGS:-}
  if [ -n "${RESULTS:-}" ]; then
    mkdir -p "$RESULTS"
    for step in $(keep_of "$name"); do
      png=$dir/png/$(printf 'frame_%06d.png' "$step")
      if [ -f "$png" ]; then
        cp "$png" "$RESULTS/${name}_$step.png"
        chmod 0644 "$RESULTS/${name}_$step.png"
      else
        echo "watch: $name: no frame at step $step to keep (FRAMES=$FRAMES gives a frame every $every steps)" >&2
      fi
    done
  fi
done
