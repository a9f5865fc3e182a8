# The cloud in the edge + cloud topology (deploy/README.md): the router every site links to and the dashboards
# connect to (mutual TLS, access control per site), pose replicas for the sites, and the store. The same on
# Kubernetes: deploy/k8s/ (there the router's file is the generated router-cloud.json5 in its ConfigMap).
#   docker-compose -f deploy/edge-cloud/compose.cloud.yaml up -d --scale pose=1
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
    command: ["router", "--config", "/etc/imocap/generated/router-cloud.json5", "--instance", "cloud"]
    ports:
      - "7448:7448"   # sites' routers and dashboards (mutual TLS only)
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 7448), 2).close()"]
      interval: 10s
      timeout: 5s
      retries: 3

  # Pose replicas split the subjects by hash: add pose-1 ... with IMOCAP_POSE_SHARD i/n (or use deploy/k8s).
  pose-0:
    <<: *imocap
    command: ["pose", "serve", "--config", "/etc/imocap/generated/clients/pose-cloud.json5"]
    environment:
      IMOCAP_INSTANCE: cloud-pose-0
      IMOCAP_POSE_SHARD: 0/1
      IMOCAP_POSE_SUBJECTS: clinicA/*,homeB/*   # inside its role's sites (a wider subscription is denied whole)
      IMOCAP_ROUTER: tls/router:7448   # the generated file names the public endpoint; inside, the service name
    depends_on:
      router:
        condition: service_healthy

  store:
    <<: *imocap
    command: ["store", "serve", "--config", "/etc/imocap/generated/clients/store.json5"]
    environment:
      IMOCAP_INSTANCE: cloud-store
      IMOCAP_STORE_DIR: /var/lib/imocap/recordings
      IMOCAP_STORE_RETENTION_DAYS: "0"    # e.g. 365: recordings last written a year ago are removed
      # inside each site's uplink (sites.json5): a subscription wider than a link allows gets nothing across it
      IMOCAP_STORE_KEYS: >-
        mocap/clinicA/*/imu/**/orientation,mocap/clinicA/*/segments,mocap/clinicA/*/joints,mocap/clinicA/*/pose,mocap/clinicA/*/events,mocap/homeB/**
      IMOCAP_ROUTER: tls/router:7448
    volumes:
      - ./generated:/etc/imocap/generated:ro
      - ./certs:/etc/imocap/certs:ro
      - recordings:/var/lib/imocap/recordings
    stop_grace_period: 10s
    depends_on:
      router:
        condition: service_healthy

volumes:
  recordings:
