#!/bin/sh
# Differential check of firmware/core against a base commit (default: HEAD): both built natively,
# driven by driver.cpp with the same random streams. Usage: tests/device_diff/device_diff.sh [base] [seeds] [steps]
set -e
root=$(cd "$(dirname "$0")/../.." && pwd)
base=${1:-HEAD}
out=$(mktemp -d)
mkdir -p "$out/old"
for f in $(git -C "$root" ls-tree --name-only "$base" firmware/core/); do git -C "$root" show "$base:$f" > "$out/old/$(basename "$f")"; done
CXX="${CXX:-g++} -O2 -std=c++14 -w"
objs=""
for f in "$out"/old/*.cpp; do $CXX -Dwrist=wrist_old -I"$out/old" -c "$f" -o "$f.o"; objs="$objs $f.o"; done
$CXX -Dwrist=wrist_old -DSIDE=old_ -I"$out/old" -c "$root/tests/device_diff/side.cpp" -o "$out/side_old.o"
for f in "$root"/firmware/core/*.cpp; do $CXX -I"$root/firmware/core" -c "$f" -o "$out/new_$(basename "$f").o"; objs="$objs $out/new_$(basename "$f").o"; done
$CXX -DSIDE=new_ -I"$root/firmware/core" -c "$root/tests/device_diff/side.cpp" -o "$out/side_new.o"
$CXX -I"$root/firmware/core" "$root/tests/device_diff/driver.cpp" $objs "$out/side_old.o" "$out/side_new.o" -o "$out/device_diff"
"$out/device_diff" ${2:-40} ${3:-20000}
