# The lab on three hosts: the mainframe workstation (the core router, the runner), the
# mocap PC beside the cameras (with the recorder), and the cars' computers (agents and, for
# virtual cars, their emulators). `minicity deploy deployments/lab3.yaml --print` prints what
# to start on each; `--local-netns --out DIR` runs it here, every host a network namespace.
scenario: roundabout
hosts:
  - {name: main, address: 10.77.0.1, runs: [runner, mainframe]}
  - {name: mocap, address: 10.77.0.2, runs: [mocap, recorder]}
  - {name: cars, address: 10.77.0.3, runs: [agent, emulator, station, aerial]}
