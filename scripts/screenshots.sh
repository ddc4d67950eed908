#!/usr/bin/env bash
# Regenerates the screenshots in docs/screenshots/, in the full look a GPU gets (`--look full`:
# 4x multisampling, shadows, detail; slow but fine on a software adapter): the offscreen race
# views (`lockrace render`: chase, overview, a car close-up; every track in tracks/)
# and the window's screens (`lockrace play --screenshot`): main menu, lobby, race with HUD,
# results, the championship table, a time trial's ghost, the start lights, the wrong-way warning (driven with keys by xdotool: apt-get install
# xdotool). Needs any wgpu adapter (software Vulkan works: apt-get install mesa-vulkan-drivers)
# and, for the window, a display: without one it starts Xvfb (apt-get install xvfb).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --features render
bin=target/release/lockrace
render() { target/release/lockrace render --look full "$@"; }
out=docs/screenshots
mkdir -p "$out"
render --track circuit --cars 8 --tick 600 --camera chase --size 1280x720 --out $out/circuit-chase.png
render --track arena --cars 4 --tick 200 --camera overview --size 1280x720 --out $out/arena-overview.png
# A car close-up (its glTF model) on the grid, the next cars behind it.
render --track circuit --cars 5 --tick 60 --camera closeup --size 1280x720 --out $out/car-closeup.png
# Every track built from a centre line, from the chase camera and from above.
mkdir -p $out/tracks
for track in circuit hillside oval eight rally arena; do
  render --track $track --cars 6 --tick 700 --camera chase --size 960x540 --out $out/tracks/$track-chase.png
  render --track $track --cars 6 --tick 700 --camera overview --size 960x540 --out $out/tracks/$track-above.png
done

xvfb_pid=""
if [ -z "${DISPLAY:-}" ]; then
  export DISPLAY=:97
  Xvfb $DISPLAY -screen 0 1280x720x24 -nolisten tcp >/dev/null 2>&1 &
  xvfb_pid=$!
  trap '[ -n "$xvfb_pid" ] && kill $xvfb_pid' EXIT
  for _ in $(seq 50); do [ -e /tmp/.X11-unix/X97 ] && break; sleep 0.1; done
fi
# A settings file of its own, so the pictures do not depend on the player's.
settings=$(mktemp -d)/settings.ron
play() { $bin play --size 1280x720 --settings "$settings" --look full "$@"; }
play --screenshot $out/menu.png --screenshot-on menu --screenshot-after 1
play --lobby --track circuit --screenshot $out/lobby.png --screenshot-on lobby --screenshot-after 1
play --local 7 --track circuit --laps 2 --autopilot --screenshot $out/race.png --screenshot-on race --screenshot-after 12
play --local 3 --track arena --laps 1 --autopilot --screenshot $out/results.png --screenshot-on results --screenshot-after 1
# The standings tower with lap times and a split, in the second lap.
play --local 7 --track circuit --laps 3 --autopilot --countdown 1 --screenshot $out/standings-tower.png --screenshot-on race --screenshot-after 45
# The replay viewer on the circuit's golden replay.
play --replay tests/golden/replays/circuit.lrr --screenshot $out/replay-viewer.png --screenshot-on race --screenshot-after 6
# The championship table after the first race of a three-race tournament.
play --local 3 --races 3 --track arena --laps 1 --autopilot --countdown 0 --screenshot $out/championship.png --screenshot-on results --screenshot-after 1
# A time trial against the ghost of a bot's best lap (the player waits on the grid).
ghost=$(mktemp -d)/ghost.lrr
$bin sim --track arena --cars 1 --laps 2 --record "$ghost" >/dev/null
play --time-trial --ghost "$ghost" --laps 1 --screenshot $out/ghost-lap.png --screenshot-on race --screenshot-after 6
# The same replay on a TV camera (C switches to it).
play --replay tests/golden/replays/circuit.lrr --screenshot $out/replay-tv.png --screenshot-on race --screenshot-after 7 &
window=$!
xdotool search --sync --name lockrace windowfocus --sync
sleep 1
xdotool key c
wait $window
# Two of the three red lights lit (1.4 s into the 3 s countdown).
play --local 3 --track circuit --screenshot $out/start-lights.png --screenshot-on race --screenshot-after 1.4
# Wrong way: alone, no countdown; keys turn the car round on the grid and drive it back.
play --local 0 --track circuit --countdown 0 --screenshot $out/wrong-way.png --screenshot-on race --screenshot-after 9 &
window=$!
xdotool search --sync --name lockrace windowfocus --sync
sleep 1
xdotool keydown Up Left; sleep 2.6; xdotool keyup Left; sleep 2.5; xdotool keyup Up
wait $window
echo "screenshots written to $out/"
