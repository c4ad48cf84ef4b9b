# teleassist on one machine: a Zenoh router, one container per service, the lake on a named
# volume, Prometheus and Grafana. Every port is published on the host's loopback only.
#
#   cd deploy && docker compose up -d                       # the demo: a synthetic user (profile "synthetic", see .env)
#   COMPOSE_PROFILES=sip-and-puff docker compose up -d      # a real sip-and-puff instead (see README.md: USB devices)
#   TELEASSIST_INTERFACE=joystick COMPOSE_PROFILES=joystick docker compose up -d   # a joystick: every container follows it
#   COMPOSE_PROFILES=synthetic,study docker compose up -d   # plus the study web app on http://127.0.0.1:8080
#
# Without a Docker engine, `teleassist up --profile compose --router-config deploy/zenoh/router.json5`
# runs the same services as local processes in client mode against a teleassist-hosted router
# (tests/deploy checks that this file and the embedded deployment list the same services).
#
# Each service reads the embedded deployment (the image's default.toml) plus this environment:
# client mode against the router, its /metrics on 0.0.0.0:9464 inside its container (reachable by
# Prometheus on the compose network only; nothing publishes 9464), and the data folders below.
name: teleassist

x-env: &env
  TELEASSIST_SESSION: ${TELEASSIST_SESSION:-demo}
  TELEASSIST_INTERFACE: ${TELEASSIST_INTERFACE:-sip_and_puff}   # the session's interface, for every stage
  TELEASSIST_LAKE: /data/lake
  TELEASSIST_MODEL_STORE: /data/models
  TELEASSIST_BUS_MODE: client
  TELEASSIST_BUS_CONNECT: tcp/zenoh-router:7447

x-service: &service
  image: teleassist:${TELEASSIST_IMAGE_TAG:-0.1.0}
  build:
    context: ..
    dockerfile: deploy/Dockerfile
  restart: unless-stopped
  stop_grace_period: 10s
  read_only: true
  tmpfs: [/tmp]
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]
  volumes:
    - lake:/data/lake
    - models:/data/models

x-health: &health
  interval: 10s
  timeout: 9s
  retries: 3
  start_period: 30s

services:
  zenoh-router:
    image: eclipse/zenoh:1.10.2   # the same version as the eclipse-zenoh Python package (tests/deploy checks)
    command: ["-c", "/etc/zenoh/router.json5"]
    restart: unless-stopped
    volumes:
      - ./zenoh/router.json5:/etc/zenoh/router.json5:ro
    ports:
      - "127.0.0.1:7447:7447"     # `teleassist spy --mode client --connect tcp/127.0.0.1:7447` from the host

  # consumers first, as `teleassist up` starts them: each waits for the one before to be healthy
  logger:
    <<: *service
    command: ["run", "logger", "--instance", "logger"]
    environment:
      <<: *env
      TELEASSIST__LOGGER__METRICS_HOST: 0.0.0.0
      TELEASSIST__LOGGER__METRICS_PORT: 9464
    healthcheck:
      <<: *health
      test: ["CMD", "teleassist", "health", "logger", "--quiet"]
    depends_on:
      zenoh-router: { condition: service_started }

  inference:
    <<: *service
    command: ["run", "inference", "--instance", "inference"]
    environment:
      <<: *env
      TELEASSIST__INFERENCE__METRICS_HOST: 0.0.0.0
      TELEASSIST__INFERENCE__METRICS_PORT: 9464
    healthcheck:
      <<: *health
      test: ["CMD", "teleassist", "health", "inference", "--quiet"]
    depends_on:
      logger: { condition: service_healthy }

  policy:
    <<: *service
    command: ["run", "policy", "--instance", "policy"]
    environment:
      <<: *env
      TELEASSIST__POLICY__METRICS_HOST: 0.0.0.0
      TELEASSIST__POLICY__METRICS_PORT: 9464
    healthcheck:
      <<: *health
      test: ["CMD", "teleassist", "health", "policy", "--quiet"]
    depends_on:
      inference: { condition: service_healthy }

  simulator:
    <<: *service
    command: ["run", "simulator", "--instance", "simulator"]
    environment:
      <<: *env
      TELEASSIST__SIMULATOR__METRICS_HOST: 0.0.0.0
      TELEASSIST__SIMULATOR__METRICS_PORT: 9464
    healthcheck:
      <<: *health
      test: ["CMD", "teleassist", "health", "simulator", "--quiet"]
    depends_on:
      policy: { condition: service_healthy }

  # --- input adapters: one profile per source; run exactly one (they share the instance name) ---
  adapter:
    <<: *service
    profiles: [synthetic]
    command: ["run", "adapter", "--instance", "adapter"]
    environment:
      <<: *env
      TELEASSIST__ADAPTER__METRICS_HOST: 0.0.0.0
      TELEASSIST__ADAPTER__METRICS_PORT: 9464
    healthcheck:
      <<: *health
      test: ["CMD", "teleassist", "health", "adapter", "--quiet"]
    depends_on:
      simulator: { condition: service_healthy }

  adapter-sip-and-puff:
    <<: *service
    profiles: [sip-and-puff]
    command: ["run", "adapter", "--instance", "adapter", "--set", "interface=sip_and_puff", "--set", "source=device"]
    environment:
      <<: *env
      TELEASSIST__ADAPTER__METRICS_HOST: 0.0.0.0
      TELEASSIST__ADAPTER__METRICS_PORT: 9464
    volumes:  # USB pass-through, see README.md: the host's input devices, hot-plug included
      - lake:/data/lake
      - models:/data/models
      - /dev/input:/dev/input:ro
    device_cgroup_rules: ["c 13:* rmw"]
    group_add: ["${INPUT_GID:-65534}"]
    healthcheck:
      <<: *health
      test: ["CMD", "teleassist", "health", "adapter", "--quiet"]
    depends_on:
      simulator: { condition: service_healthy }

  adapter-joystick:
    <<: *service
    profiles: [joystick]
    command: ["run", "adapter", "--instance", "adapter", "--set", "interface=joystick", "--set", "source=device"]
    environment:
      <<: *env
      TELEASSIST__ADAPTER__METRICS_HOST: 0.0.0.0
      TELEASSIST__ADAPTER__METRICS_PORT: 9464
    volumes:
      - lake:/data/lake
      - models:/data/models
      - /dev/input:/dev/input:ro
    device_cgroup_rules: ["c 13:* rmw"]
    group_add: ["${INPUT_GID:-65534}"]
    healthcheck:
      <<: *health
      test: ["CMD", "teleassist", "health", "adapter", "--quiet"]
    depends_on:
      simulator: { condition: service_healthy }

  adapter-head-array:
    <<: *service
    profiles: [head-array]
    command: ["run", "adapter", "--instance", "adapter", "--set", "interface=head_array", "--set", "source=device"]
    environment:
      <<: *env
      TELEASSIST__ADAPTER__METRICS_HOST: 0.0.0.0
      TELEASSIST__ADAPTER__METRICS_PORT: 9464
    volumes:
      - lake:/data/lake
      - models:/data/models
      - /dev/input:/dev/input:ro
    device_cgroup_rules: ["c 13:* rmw"]
    group_add: ["${INPUT_GID:-65534}"]
    healthcheck:
      <<: *health
      test: ["CMD", "teleassist", "health", "adapter", "--quiet"]
    depends_on:
      simulator: { condition: service_healthy }

  # --- the study web app (experimenter console and participant display) ---
  study:
    <<: *service
    profiles: [study]
    command: ["run", "study", "--instance", "study"]
    environment:
      <<: *env
      TELEASSIST__STUDY__HOST: 0.0.0.0        # inside the container; published on the host's loopback below
      TELEASSIST__STUDY__PORT: 8080
      TELEASSIST__STUDY__STATE_DIR: /data/study
      TELEASSIST__STUDY__METRICS_HOST: 0.0.0.0
      TELEASSIST__STUDY__METRICS_PORT: 9464
    volumes:
      - lake:/data/lake
      - models:/data/models
      - study:/data/study
    ports:
      - "127.0.0.1:8080:8080"
    healthcheck:
      <<: *health
      test: ["CMD", "teleassist", "health", "study", "--quiet"]
    depends_on:
      simulator: { condition: service_healthy }

  # --- monitoring ---
  prometheus:
    image: prom/prometheus:v2.53.0
    command: ["--config.file=/etc/prometheus/prometheus.yml", "--storage.tsdb.path=/prometheus", "--storage.tsdb.retention.time=30d"]
    restart: unless-stopped
    volumes:
      - ./prometheus/prometheus.yml:/etc/prometheus/prometheus.yml:ro
      - prometheus:/prometheus
    ports:
      - "127.0.0.1:9090:9090"

  grafana:
    image: grafana/grafana:11.1.0
    restart: unless-stopped
    environment:
      # read-only dashboards without a login, on the host's loopback only; no default admin password
      # exists because neither the login form nor basic auth is enabled (see README.md to administer)
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
      GF_AUTH_DISABLE_LOGIN_FORM: "true"
      GF_AUTH_BASIC_ENABLED: "false"
      GF_USERS_ALLOW_SIGN_UP: "false"
      GF_ANALYTICS_REPORTING_ENABLED: "false"
      GF_ANALYTICS_CHECK_FOR_UPDATES: "false"
      GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH: /var/lib/grafana/dashboards/teleassist.json
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dashboards:/var/lib/grafana/dashboards:ro
      - grafana:/var/lib/grafana
    ports:
      - "127.0.0.1:3000:3000"
    depends_on:
      prometheus: { condition: service_started }

volumes:
  lake:         # the Parquet lake the logger writes (back it up; `teleassist pool push` sends it to a bucket)
  models:       # the model store: personalised user models, every version kept
  study:        # the study app's per-participant protocol state
  prometheus:
  grafana:
