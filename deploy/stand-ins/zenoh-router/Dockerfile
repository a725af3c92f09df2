# A stand-in for eclipse/zenoh:1.10.2, for machines that cannot reach Docker Hub (see
# deploy/README.md, "Stand-in base images"). Not for production: the real router is Rust's zenohd.
#
# Built by scripts/compose_smoke.sh from a local Debian rootfs (mmdebstrap -> docker import) with
# python3, python3-venv and netcat-openbsd, tagged BASE_IMAGE; the build context holds this file,
# zenohd.py and the eclipse-zenoh wheel. What it keeps from the real image: the entrypoint runs
# `zenohd "$@"` (so compose's `command: ["-c", FILE]` works unchanged), it listens where the config
# says, RUST_LOG is honoured, and `nc -z` exists for compose's healthcheck. It runs as root, as the
# real image does.
ARG BASE_IMAGE
FROM ${BASE_IMAGE}

COPY eclipse_zenoh-*.whl /tmp/
RUN python3 -m venv /opt/zenoh \
    && /opt/zenoh/bin/pip install --no-index --no-cache-dir /tmp/eclipse_zenoh-*.whl \
    && rm /tmp/eclipse_zenoh-*.whl
COPY zenohd.py /zenohd
RUN chmod 0755 /zenohd

LABEL org.diffuseloco.stand-in="eclipse/zenoh:1.10.2 (python zenoh router, not zenohd)"
ENV RUST_LOG=info
EXPOSE 7447/tcp
ENTRYPOINT ["/zenohd"]
