# One site's box in the edge + cloud topology (deploy/README.md): its router, linked to the cloud's over mutual TLS,
# and ingest, fusion, anatomy (pose too with --profile pose, where the box is strong enough). Every link is mutual
# TLS with access control, from the files 'imocap acl' generated (./generated) and the certificates (./certs).
#   SITE=clinicA docker-compose -f deploy/edge-cloud/compose.site.yaml up -d
version: "3.8"

x-imocap: &imocap
  build:
    context: ../..
    dockerfile: deploy/Dockerfile
  image: imocap:latest
  restart: unless-stopped
  volumes:
    - ./generated:/etc/imocap/generated:ro
    - ./certs:/etc/imocap/certs:ro

services:
  router:
    <<: *imocap
    command: ["router", "--config", "/etc/imocap/generated/router-${SITE:-clinicA}.json5", "--instance", "${SITE:-clinicA}"]
    ports:
      - "7448:7448"   # the site's own clients on the LAN (dashboards on site); the cloud link is outgoing
    healthcheck:      # TCP only: 'imocap health' needs a member allowed to query liveliness (deploy/README.md)
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 7448), 2).close()"]
      interval: 10s
      timeout: 5s
      retries: 3

  ingest:
    <<: *imocap
    command: ["ingest", "--config", "/etc/imocap/generated/clients/ingest-${SITE:-clinicA}.json5", "--instance", "${SITE:-clinicA}"]
    environment:
      IMOCAP_INGEST_PORT: /dev/ttyUSB0
      IMOCAP_SUBJECT: ${SITE:-clinicA}/${PERSON:-p01}
    devices: ["/dev/ttyUSB0:/dev/ttyUSB0"]
    depends_on:
      router:
        condition: service_healthy

  fusion:
    <<: *imocap
    command: ["fusion", "serve", "--config", "/etc/imocap/generated/clients/pipeline-${SITE:-clinicA}.json5"]
    environment:
      IMOCAP_INSTANCE: ${SITE:-clinicA}-fusion
      IMOCAP_FUSION_STATE_DIR: /var/lib/imocap/fusion
    volumes:
      - ./generated:/etc/imocap/generated:ro
      - ./certs:/etc/imocap/certs:ro
      - fusion-state:/var/lib/imocap/fusion
    stop_grace_period: 10s
    depends_on:
      router:
        condition: service_healthy

  anatomy:
    <<: *imocap
    command: ["anatomy", "serve", "--config", "/etc/imocap/generated/clients/pipeline-${SITE:-clinicA}.json5"]
    environment:
      IMOCAP_INSTANCE: ${SITE:-clinicA}-anatomy
      IMOCAP_ANATOMY_STATE_DIR: /var/lib/imocap/anatomy
    volumes:
      - ./generated:/etc/imocap/generated:ro
      - ./certs:/etc/imocap/certs:ro
      - anatomy-state:/var/lib/imocap/anatomy
    depends_on:
      router:
        condition: service_healthy

  pose:   # only with --profile pose; otherwise the cloud's pose replicas serve this site
    <<: *imocap
    profiles: ["pose"]
    command: ["pose", "serve", "--config", "/etc/imocap/generated/clients/pipeline-${SITE:-clinicA}.json5"]
    environment:
      IMOCAP_INSTANCE: ${SITE:-clinicA}-pose
    depends_on:
      router:
        condition: service_healthy

volumes:
  fusion-state:
  anatomy-state:
