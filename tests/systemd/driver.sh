#!/bin/bash
# Runs inside the systemd VM (unit msvs-systemd-test.service, after multi-user.target): the robot
# service installed by `cmake --install`, started and checked through systemctl. One line per check
# on the serial console ("SD: ok ..." or "SD: FAIL ..."), then HIL-RC=<failures> and power-off.
set -u
# Opening the console pty makes it this session's controlling terminal: when msvs dies (the watchdog,
# kill -9) its master side hangs up, which must not end the driver.
trap '' HUP
fails=0
ok() { echo "SD: ok $*"; }
bad() { echo "SD: FAIL $*"; fails=$((fails + 1)); }
unit_prop() { systemctl show -p "$1" --value msvs; }

conf=/usr/local/etc/msvs/msvs.toml
t=/run/msvs-test
mkdir -p $t
ms_since() { echo $(( ($(date +%s%N) - $1) / 1000000 )); }
wait_for() {  # wait_for SECONDS COMMAND...: true once COMMAND succeeds
  local end=$(( $(date +%s) + $1 )); shift
  until "$@"; do [ "$(date +%s)" -lt "$end" ] || return 1; sleep 0.5; done
}

# 1. Simulated hardware (the desk config): start, status, stop, a bad config.
cp /opt/msvs-test/desk.toml $conf
t0=$(date +%s%N)
if systemctl start msvs; then ok "desk: systemctl start: active after $(ms_since $t0) ms"; else bad "desk: start failed"; fi
status=$(unit_prop StatusText)
case "$status" in
  *IDLE*) ok "desk: StatusText carries the loop state: $status" ;;
  *) bad "desk: StatusText without the loop state: '$status'" ;;
esac
systemctl stop msvs
echo 'frobnicate = 1' >>$conf
if systemctl start msvs 2>/dev/null; then bad "a bad config started"; else ok "a bad config fails the start (ExecStartPre)"; fi
if journalctl -u msvs --no-pager | grep -q frobnicate; then ok "the journal names the bad key"; else bad "the journal does not name the bad key"; fi
systemctl reset-failed msvs

# 2. The robot's transports: vcan0 with the emulated base, the camera ring written by the emulator
# under the service's own dynamic user (as msvs-camera.service does).
for m in can can-raw can-dev vcan; do insmod /opt/msvs-test/mod/$m.ko || bad "insmod $m"; done
ip link add dev vcan0 type vcan && ip link set vcan0 up || bad "vcan0"
mkfifo $t/emu.in
exec 3<>$t/emu.in  # the emulator ends when its stdin closes: the driver holds it open
candump -L vcan0 >$t/can.log &
dump=$!
cp /opt/msvs-test/robot.toml $conf
# READY=1 needs the loop, CAN and camera threads all making progress: with the base answering on
# vcan0 but no camera ring yet, the start must fail (TimeoutStartSec) rather than report ready.
systemctl stop scout-emu 2>/dev/null
systemd-run --quiet --unit=scout-emu-nocam -p DynamicUser=yes -p User=msvs -p StandardInput=file:$t/emu.in \
  -p StandardOutput=journal /opt/msvs-test/msvs-scout-emu --iface vcan0 || bad "emulator start"
t0=$(date +%s%N)
if systemctl start msvs 2>/dev/null; then
  bad "started (READY=1) without a camera"
  systemctl stop msvs
else
  ok "no camera: the start fails after $(ms_since $t0) ms, READY=1 never sent ($(unit_prop StatusText))"
fi
systemctl reset-failed msvs
systemctl stop scout-emu-nocam
systemd-run --quiet --unit=scout-emu -p DynamicUser=yes -p User=msvs -p StandardInput=file:$t/emu.in \
  -p StandardOutput=journal /opt/msvs-test/msvs-scout-emu --iface vcan0 --world /opt/msvs-test/robot.toml \
  --ring msvs-camera || bad "emulator start"
wait_for 20 test -e /dev/shm/msvs-camera || bad "the emulator's camera ring did not appear"
t0=$(date +%s%N)
if systemctl start msvs; then
  ok "robot: start on vcan0 and the ring (hardened unit): active after $(ms_since $t0) ms"
else
  bad "robot: start failed"
  journalctl -u msvs --no-pager | tail -15 | sed 's/^/SD: journal: /'
fi
echo "SD: robot: StatusText $(unit_prop StatusText)"
# The unit's capabilities (CAP_SYS_NICE, CAP_IPC_LOCK) and system call filter still allow the
# real-time classes and the locked memory the config asks for.
threads=$(journalctl -u msvs -o cat --no-pager | grep 'msvs run: threads:' | tail -1)
echo "SD: $threads"
case "$threads" in
  *"can SCHED_FIFO"*"loop SCHED_FIFO"*) ok "the hardened unit runs the CAN and loop threads SCHED_FIFO" ;;
  *) bad "no SCHED_FIFO under the unit: $threads" ;;
esac
if journalctl -u msvs -o cat --no-pager | grep -q 'mlockall failed'; then bad "mlockall failed under the unit"; else ok "memory locked"; fi

# The ROS 2 bridge's unit: the same dynamic user as msvs, so the link socket msvs keeps in its
# RuntimeDirectory (/run/msvs/bridge.sock, mode 0600) opens for it; DDS comes up under its hardening.
bridge_links() { journalctl -u msvs-ros2-bridge -o cat --no-pager | grep -c 'connected to msvs at /run/msvs/bridge.sock'; }
linked() { [ "$(bridge_links)" -ge "$1" ]; }
if systemctl start msvs-ros2-bridge && wait_for 30 linked 1; then
  ok "msvs-ros2-bridge.service: DDS up, linked to msvs over /run/msvs/bridge.sock"
else
  bad "msvs-ros2-bridge.service: no link ($(systemctl is-active msvs-ros2-bridge))"
  journalctl -u msvs-ros2-bridge --no-pager | tail -8 | sed 's/^/SD: journal: /'
  journalctl -u msvs -o cat --no-pager | grep -i bridge | tail -4 | sed 's/^/SD: msvs journal: /'
  ls -la /run/msvs 2>&1 | sed 's/^/SD: /'
fi

# The operator captures the reference on the console: the service stores it (reference.path).
ref=/var/lib/msvs/reference.msvsref
console() {  # console LINE: one line to the service's console pty (kept open on fd 4)
  [ -e /var/lib/msvs/console ] && exec 4<>/var/lib/msvs/console && echo "$1" >&4
}
wait_for 20 test -e /var/lib/msvs/console || bad "no console pty link"
console "ref capture" || bad "console: cannot write"
if wait_for 60 test -s $ref; then ok "ref capture on the console: the reference is stored"; else bad "no reference stored"; fi

# Watchdog: the stopped process sends no WATCHDOG=1; systemd kills it after WatchdogSec and
# restarts it.
n0=$(unit_prop NRestarts)
pid=$(unit_prop MainPID)
t0=$(date +%s%N)
kill -STOP "$pid"
restarted() { [ "$(unit_prop NRestarts)" -gt "$n0" ] && [ "$(systemctl is-active msvs)" = active ]; }
if wait_for 60 restarted; then ok "watchdog: a stopped msvs was killed and restarted in $(ms_since $t0) ms"; else bad "watchdog: no restart (NRestarts $(unit_prop NRestarts))"; fi

# A crash while the robot was carried away: SIGKILL, restarted by Restart=on-failure with the
# stored reference, and `start` on the console servos back to the same goal.
echo "teleport -0.1 0.02 3" >&3
n0=$(unit_prop NRestarts)
kill -9 "$(unit_prop MainPID)"
if wait_for 60 restarted; then ok "kill -9: restarted"; else bad "kill -9: no restart"; fi
if journalctl -u msvs --no-pager | grep -q "reference loaded from $ref"; then ok "the restarted service loaded the stored reference"; else bad "the stored reference was not loaded"; fi
zero_until=$(wc -l <$t/can.log)
# The killed run's recording was kept, cut; msvs mcap recover reads its complete chunks.
rec=$(/usr/local/bin/msvs mcap recover /var/lib/msvs/run.prev.mcap $t/prev.mcap 2>&1 || true)
echo "SD: $rec"
case "$rec" in *"stopped: "*) n=$(echo "$rec" | sed -n 's/.*: \([0-9][0-9]*\) messages.*/\1/p'); if [ -n "$n" ] && [ "$n" -gt 0 ]; then ok "the killed run's recording was kept and recovers $n messages"; else bad "the killed run's recording holds no message"; fi ;;
  *) bad "the killed run's recording: $rec" ;; esac
# The bridge found msvs again after each restart (RuntimeDirectoryPreserve=restart keeps /run/msvs).
if wait_for 30 linked 3; then ok "the bridge relinked after the watchdog and kill -9 restarts"; else bad "the bridge linked $(bridge_links) times, not 3"; fi
sleep 2
wait_for 20 test -e /var/lib/msvs/console && console "start" || bad "console: start"
t0=$(date +%s%N)
converged() { case "$(unit_prop StatusText)" in CONVERGED*) return 0 ;; *) return 1 ;; esac; }
if wait_for 300 converged; then ok "start: CONVERGED in $(ms_since $t0) ms"; else bad "start: not converged ($(unit_prop StatusText))"; fi
echo pose >&3
sleep 1
pose=$(journalctl -u scout-emu -o cat --no-pager | grep '^pose ' | tail -1)
echo "SD: emulated base: $pose"
# The line must hold three numbers: a missing or garbled pose is a failure, never "at the goal".
if sh /opt/msvs-test/pose_at_goal.sh "$pose" 0.01 0.5; then
  ok "back at the goal within 1 cm and 0.5 degrees of ground truth"
else
  bad "not at the goal: $pose"
fi

# The live view under the hardened unit (AF_INET on loopback only): a WebSocket upgrade with the
# Foxglove subprotocol is answered 101.
live=$(timeout 5 bash -c 'exec 5<>/dev/tcp/127.0.0.1/8765; printf "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n" >&5; head -1 <&5' 2>&1 || true)
case "$live" in *"101 Switching Protocols"*) ok "live view: the upgrade is answered 101 under the hardened unit" ;; *) bad "live view: $live" ;; esac

# Stop: exit 0 within TimeoutStopSec.
t0=$(date +%s%N)
systemctl stop msvs
result=$(unit_prop Result)
code=$(unit_prop ExecMainStatus)
ms=$(ms_since $t0)
if [ "$result" = success ] && [ "$code" = 0 ]; then ok "robot: systemctl stop: exit 0 in $ms ms"; else bad "robot: stop: result $result, exit $code"; fi

# Every motion command the base got (0x111: linear and angular speed in bytes 0-3) until `start`
# was zero: through start-up, the capture, the watchdog kill and the crash; and the last ones,
# after `systemctl stop`, too.
sleep 1
kill "$dump" 2>/dev/null
n=$(head -n "$zero_until" $t/can.log | grep -c ' vcan0 111#' || true)
moving=$(head -n "$zero_until" $t/can.log | grep ' vcan0 111#' | grep -vc ' vcan0 111#00000000' || true)
if [ "$n" -gt 0 ] && [ "$moving" = 0 ]; then ok "before start the base got $n motion commands, all zero"; else bad "before start: $n motion commands, $moving non-zero"; fi
servo=$(tail -n +"$((zero_until + 1))" $t/can.log | grep -c ' vcan0 111#[0-9A-F]*' || true)
moved=$(tail -n +"$((zero_until + 1))" $t/can.log | grep ' vcan0 111#' | grep -vc ' vcan0 111#00000000' || true)
last=$(grep ' vcan0 111#' $t/can.log | tail -1)
echo "SD: servoing: $servo commands, $moved non-zero; the last: ${last##* }"
case "$last" in *" vcan0 111#00000000"*) ok "the last command, after stop, is zero" ;; *) bad "the last command is not zero: $last" ;; esac
# The stopped run's recording is complete (its summary written at stop).
rec=$(/usr/local/bin/msvs mcap recover /var/lib/msvs/run.mcap $t/run.mcap 2>&1 || true)
echo "SD: $rec"
case "$rec" in *"the file was complete"*) ok "the stopped run's recording is complete" ;; *) bad "the stopped run's recording: $rec" ;; esac

score=$(systemd-analyze security msvs 2>/dev/null | sed -n 's/.*Overall exposure level for msvs.service: \([0-9.]*\).*/\1/p')
echo "SD: security exposure ${score:-unknown}"

echo "HIL-RC=$fails"
sync
echo o >/proc/sysrq-trigger
