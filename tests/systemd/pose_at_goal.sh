#!/bin/sh
# pose_at_goal.sh "POSE LINE" [T_M] [YAW_DEG]: exit 0 when the emulator's `pose x y yaw ...` line holds
# three numbers within T_M (default 0.01 m) and YAW_DEG (default 0.5 degree) of the goal; a missing,
# garbled or non-finite pose is a failure, never "at the goal".
line=$1 t=${2:-0.01} r=${3:-0.5}
num='-?[0-9]+(\.[0-9]+)?([eE][-+]?[0-9]+)?'
echo "$line" | grep -Eq "^pose $num $num $num( |$)" || exit 1
echo "$line" | awk -v t="$t" -v r="$r" '{x=$2; y=$3; yaw=$4; exit !(x*x < t*t && y*y < t*t && yaw*yaw < (r*3.14159265/180)^2)}'
