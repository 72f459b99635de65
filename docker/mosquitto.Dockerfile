# The MQTT broker of the compose demo: Debian's mosquitto on the same kind of base.
ARG BASE=python:3.11-slim-bookworm
FROM ${BASE}
RUN set -eu; \
    if ! command -v mosquitto >/dev/null || ! command -v mosquitto_sub >/dev/null; then \
        apt-get update; \
        DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
            mosquitto mosquitto-clients; \
        rm -rf /var/lib/apt/lists/*; \
    fi
COPY mosquitto.conf /etc/mosquitto/palletizer.conf
USER mosquitto
HEALTHCHECK --interval=2s --timeout=5s --retries=30 \
    CMD ["mosquitto_sub", "-h", "127.0.0.1", "-t", "$SYS/broker/uptime", "-C", "1", "-W", "4"]
CMD ["/usr/sbin/mosquitto", "-c", "/etc/mosquitto/palletizer.conf"]
