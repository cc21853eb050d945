# The lab's system: the compiled Master on the runtime at 1 kHz, the robot behind the hardware
# I/O block. By default the robot is simulated in-process (the plant FMU, no external push: the
# operator's hand is the push on the real robot); `zerog run diagrams/systems/emulation.yaml
# --io udp://ROBOT:PORT` talks to the real robot (or to `zerog robot-sim`) instead.
system: emulation
description: "zero-gravity emulation: Master FMU + Titan II through the hardware I/O block"
step: 1 ms
master: gauss-seidel
fmus:
  master: {diagram: ../master.yaml}
io:
  backend: sim
  plant: {diagram: ../plant.yaml, start: {fe: [0, 0, 0, 0, 0, 0]}}
  ports: {q: q, qd: w, torque: tauI, wrench: fs, valve: u}
connections:
  - io.q -> master.q
  - io.qd -> master.w
  - io.torque -> master.tauI
  - io.wrench -> master.fs
  - master.u -> io.valve
record: {signals: all, mat: true}
console: {endpoint: 127.0.0.1:5555, on_loss: continue}
safety:
  start: running
  valve: {limit: 1.0, rate: 200}
  link_hold: 3
  overrun: {grace: 0.5 s, hold: true, max_consecutive: 5}
