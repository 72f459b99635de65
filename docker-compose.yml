# The cell under docker compose: `docker compose up` (or docker-compose v1.29).
#   mosquitto  the MQTT broker (published on ${MQTT_PORT:-1883})
#   plc        the whole cell in one process, `palletizer emulator`: Modbus TCP published on
#              ${MODBUS_PORT:-5020}, MQTT telemetry on, faults allowed (docs/services.md)
#   demo       the HMI: home, the 27-box job; exits 0 with its JSON summary as the last line
#   web        the live web view over Modbus, as an HMI (published on ${WEB_PORT:-8080})
# The cell keeps running after the demo exits, for your own Modbus or MQTT client.
# Build args: BASE (default python:3.11-slim-bookworm), PIP_NO_INDEX / PIP_FIND_LINKS for
# an install from a wheel folder (scripts/docker-demo does that); PALLETIZER_SPEED (20).

x-palletizer-build: &palletizer-build
  context: .
  args:
    BASE: ${BASE:-python:3.11-slim-bookworm}
    PIP_NO_INDEX: ${PIP_NO_INDEX:-}
    PIP_FIND_LINKS: ${PIP_FIND_LINKS:-}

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
    command: ["emulator", "--host", "0.0.0.0", "--port", "5020",
              "--speed", "${PALLETIZER_SPEED:-20}", "--mqtt", "mosquitto:1883",
              "--cell", "cell1", "--allow-faults"]
    ports:
      - "${MODBUS_PORT:-5020}:5020"
    depends_on:
      mosquitto:
        condition: service_healthy

  demo:
    image: palletizer:local  # the plc's image (built once, with the plc)
    pull_policy: never
    command: ["hmi", "--host", "plc", "--port", "5020", "--timeout", "10",
              "run", "--home", "--json"]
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
