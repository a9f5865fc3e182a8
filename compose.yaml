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
    command: ["hub-sim", "--tcp", "0.0.0.0:5760", "--rate", "1000", "--motion", "clinic_session", "--source-seconds", "30"]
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

  # Fusion, two replicas that split the sensors by a stable hash of subject/sensor. To run n of them,
  # copy a stanza per replica with its own IMOCAP_FUSION_SHARD "i/n" and IMOCAP_INSTANCE (stop the old
  # set before starting a new n). They share the state volume: per-sensor checkpoints, so a restarted
  # replica (or the one a sensor moves to) resumes its sensors (services/fusion/README.md).
  fusion-0: &fusion
    <<: *imocap
    command: ["fusion", "serve"]
    environment: &fusion-env
      <<: *env
      IMOCAP_FUSION_SHARD: 0/2
      IMOCAP_INSTANCE: shard-0-of-2
      IMOCAP_FUSION_STATE_DIR: /var/lib/imocap/fusion
    volumes:
      - fusion-state:/var/lib/imocap/fusion
    stop_grace_period: 10s   # SIGTERM: fuse what arrived, save every state, then exit
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD-SHELL", "imocap health fusion --instance \"$$IMOCAP_INSTANCE\""]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 10s

  fusion-1:
    <<: *fusion
    environment:
      <<: *fusion-env
      IMOCAP_FUSION_SHARD: 1/2
      IMOCAP_INSTANCE: shard-1-of-2

  # Anatomy: calibrates each subject from its first still I-pose (or guided: imocap anatomy calibrate) and
  # keeps the accepted calibration in its volume, so a restart does not ask for a new I-pose.
  anatomy:
    <<: *imocap
    command: ["anatomy", "serve"]
    environment:
      <<: *env
      IMOCAP_INSTANCE: edge
      IMOCAP_ANATOMY_STATE_DIR: /var/lib/imocap/anatomy
    volumes:
      - anatomy-state:/var/lib/imocap/anatomy
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "imocap", "health", "anatomy", "--instance", "edge"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 10s

  # Pose: the shipped BiRAE model (models/) in onnxruntime, MC dropout for the epistemic sigma; replicas
  # split subjects (IMOCAP_POSE_SHARD "i/n").
  pose:
    <<: *imocap
    command: ["pose", "serve"]
    environment:
      <<: *env
      IMOCAP_INSTANCE: edge
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "imocap", "health", "pose", "--instance", "edge"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 20s

  # Store: every mocap/** message into MCAP files, one per subject session, in its volume
  # (<dir>/<site>/<person>/<session>-<part>.mcap); serves mocap/<site>/<person>/history. Copy a file out with
  # 'docker compose cp store:/var/lib/imocap/recordings ./recordings' and open it in Foxglove.
  store:
    <<: *imocap
    command: ["store", "serve"]
    environment:
      <<: *env
      IMOCAP_INSTANCE: edge
      IMOCAP_STORE_DIR: /var/lib/imocap/recordings
    volumes:
      - recordings:/var/lib/imocap/recordings
    stop_grace_period: 10s   # SIGTERM: write what arrived, close every file with its index
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "imocap", "health", "store", "--instance", "edge"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 10s

  # The dashboard (docs/dashboard.md): http://127.0.0.1:8770/ on the host. It listens on all of the container's
  # addresses (so the port can be published; it warns so) and the port is published on the host's loopback only.
  dashboard:
    <<: *imocap
    command: ["dashboard", "--listen", "0.0.0.0:8770"]
    environment:
      <<: *env
      IMOCAP_INSTANCE: edge
    ports:
      - "127.0.0.1:8770:8770"
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "imocap", "health", "dashboard", "--instance", "edge"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 10s

volumes:
  fusion-state:
  anatomy-state:
  recordings:
