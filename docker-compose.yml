# The cell under docker compose, wired as the cabinet: `docker compose up` (or docker-compose
# v1.29). One process per device, joined by the field link (docs/services.md):
#   mosquitto  the MQTT broker (published on ${MQTT_PORT:-1883})
#   plc        `palletizer plc`: the FX3U with its program and the FX2N-1PG, Modbus TCP
#              published on ${MODBUS_PORT:-5020}, the field link's master on plc:5021; its
#              clock starts once all five field services have joined
#   drive-x, drive-y, drive-z, drive-w   `palletizer drive --axis a`: one MR-J4-A each
#   mechanics  `palletizer mechanics`: the robot, its switches and the gripper
#   demo       the HMI: home, the 27-box job; exits 0 with its JSON summary as the last line
#   web        the live web view over Modbus, as an HMI (published on ${WEB_PORT:-8080})
# Every cell service publishes its own devices' telemetry and takes their faults over MQTT.
# The cell keeps running after the demo exits, for your own Modbus or MQTT client;
# `docker compose stop drive-y` is a dead drive, `docker compose start drive-y` brings it back.
# The whole cell in one process instead: PALLETIZER_FIELD=all docker compose up mosquitto plc
# demo web (the plc carries the five field devices itself).
# Build args: BASE (default python:3.11-slim-bookworm), PIP_NO_INDEX / PIP_FIND_LINKS for
# an install from a wheel folder (scripts/docker-demo does that); PALLETIZER_SPEED (20).

x-palletizer-build: &palletizer-build
  context: .
  args:
    BASE: ${BASE:-python:3.11-slim-bookworm}
    PIP_NO_INDEX: ${PIP_NO_INDEX:-}
    PIP_FIND_LINKS: ${PIP_FIND_LINKS:-}

# Healthy = the service's probe (--health-port 8081) answers "ok ...": the plc once its clock
# runs (every field device joined), a field service once the plc welcomed it.
x-probe: &probe
  test: ["CMD", "python3", "-c", "import socket, sys; s = socket.create_connection(('127.0.0.1', 8081), 2); sys.exit(0 if s.makefile().readline().startswith('ok ') else 1)"]
  interval: 2s
  timeout: 3s
  start_period: 5s
  retries: 60

# A field service: joins the plc (retrying while it starts; never again once joined).
x-field: &field
  image: palletizer:local  # the plc's image (built once, with the plc)
  pull_policy: never
  healthcheck: *probe
  restart: "no"
  depends_on:
    plc:
      condition: service_started  # (the plc is healthy only once every field device joined)

services:
  mosquitto:
    build:
      context: docker
      dockerfile: mosquitto.Dockerfile
      args:
        BASE: ${BASE:-python:3.11-slim-bookworm}
    image: palletizer-mosquitto:local
    ports:
      - "${MQTT_PORT:-1883}:1883"

  plc:
    build: *palletizer-build
    image: palletizer:local
    command: ["plc", "--host", "0.0.0.0", "--port", "5020", "--link", "0.0.0.0:5021",
              "--speed", "${PALLETIZER_SPEED:-20}", "--field", "${PALLETIZER_FIELD:-none}",
              "--dead-after-ms", "5000", "--health-port", "8081",
              "--mqtt", "mosquitto:1883", "--cell", "cell1", "--allow-faults"]
    ports:
      - "${MODBUS_PORT:-5020}:5020"
    healthcheck: *probe
    depends_on:
      mosquitto:
        condition: service_healthy

  drive-x:
    <<: *field
    command: ["drive", "--axis", "x", "--link", "plc:5021", "--connect-timeout-s", "120",
              "--health-port", "8081",
              "--mqtt", "mosquitto:1883", "--cell", "cell1", "--allow-faults"]
  drive-y:
    <<: *field
    command: ["drive", "--axis", "y", "--link", "plc:5021", "--connect-timeout-s", "120",
              "--health-port", "8081",
              "--mqtt", "mosquitto:1883", "--cell", "cell1", "--allow-faults"]
  drive-z:
    <<: *field
    command: ["drive", "--axis", "z", "--link", "plc:5021", "--connect-timeout-s", "120",
              "--health-port", "8081",
              "--mqtt", "mosquitto:1883", "--cell", "cell1", "--allow-faults"]
  drive-w:
    <<: *field
    command: ["drive", "--axis", "w", "--link", "plc:5021", "--connect-timeout-s", "120",
              "--health-port", "8081",
              "--mqtt", "mosquitto:1883", "--cell", "cell1", "--allow-faults"]
  mechanics:
    <<: *field
    command: ["mechanics", "--link", "plc:5021", "--connect-timeout-s", "120",
              "--health-port", "8081",
              "--mqtt", "mosquitto:1883", "--cell", "cell1", "--allow-faults"]

  demo:
    image: palletizer:local  # the plc's image
    pull_policy: never
    # --pace 0.1: the time-outs allow for a cell that runs ten times slower than real time
    # (it is asked for 20x; a busy machine may give it less)
    command: ["hmi", "--host", "plc", "--port", "5020", "--timeout", "10",
              "run", "--home", "--pace", "0.1", "--json"]
    healthcheck:
      disable: true
    restart: "no"
    depends_on:
      plc:
        condition: service_healthy

  web:
    image: palletizer:local  # the plc's image
    pull_policy: never
    command: ["web", "--host", "0.0.0.0", "--port", "8080", "--plc-host", "plc",
              "--plc-port", "5020"]
    environment:
      PALLETIZER_HEALTH_PORT: "8080"
    ports:
      - "${WEB_PORT:-8080}:8080"
    depends_on:
      plc:
        condition: service_healthy
