# The demo's topology in containers: a router and every service (later issues add theirs).
#   docker-compose up --build        then   docker-compose exec router imocap echo 'mocap/**'
# Configuration is by environment (IMOCAP_*); see docs/keys.md and services/*/README.md.
x-imocap: &imocap
  build:
    context: .
    dockerfile: deploy/Dockerfile
  image: imocap:latest
  restart: unless-stopped
  environment: &env
    IMOCAP_ROUTER: tcp/router:7447

services:
  router:
    <<: *imocap
    command: ["router", "--config", "deploy/router-edge.json5", "--instance", "edge"]
    ports:
      - "127.0.0.1:7447:7447"
    healthcheck:
      test: ["CMD", "imocap", "health", "router", "--router", "tcp/127.0.0.1:7447"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 5s

  # A virtual hub serving frames over TCP; with real hardware, drop it and give the ingest the
  # serial device (devices: ["/dev/ttyUSB0:/dev/ttyUSB0"], IMOCAP_INGEST_PORT: /dev/ttyUSB0).
  hub-sim:
    <<: *imocap
    command: ["hub-sim", "--tcp", "0.0.0.0:5760", "--rate", "1000"]
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 5760), 2).close()"]
      interval: 10s
      timeout: 5s
      retries: 3

  ingest:
    <<: *imocap
    command: ["ingest", "--instance", "edge"]
    environment:
      <<: *env
      IMOCAP_INGEST_PORT: socket://hub-sim:5760
      IMOCAP_SUBJECT: demo/s01
      IMOCAP_INGEST_NODES: 1=left_wrist,2=right_wrist,3=left_lower_leg,4=right_lower_leg,5=head,6=pelvis
    depends_on:
      router:
        condition: service_healthy
      hub-sim:
        condition: service_started
    healthcheck:
      test: ["CMD", "imocap", "health", "ingest", "--instance", "edge"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 10s
