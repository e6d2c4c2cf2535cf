# HuggieBot on Docker Compose: every service in its own container, all on the host's network
# (the bus stays on 127.0.0.1 unless you say otherwise), a Zenoh router with mutual TLS and the
# access table, and each service its client with its own certificate. docs/deploy.md explains.
#
#   docker-compose build                            # the images (BASE=... for another base)
#   docker-compose --profile sim up -d              # the whole robot, simulated
#   docker-compose --profile robot up -d            # on the robot: chest board and RealSense
#   docker-compose --profile replay up -d           # a recording stands in for sensor and vision
#   docker-compose --profile sim --profile record up -d   # ...and record the bus
#   docker-compose --profile sim --profile pages up -d    # ...with the face and the console
#
# With no profile only the certificates and the router start. The bus settings below come
# from the shell's environment or a .env file beside this one; every other setting
# ('huggiebot config table') goes into huggiebot.env, which every service reads.

x-build: &build
  context: .
  network: host # the build fetches uv and the locked wheels from PyPI
  args: &build-args
    BASE: ${BASE:-python:3.11-slim-bookworm}

x-bus: &bus
  HUGGIEBOT_ROBOT: ${HUGGIEBOT_ROBOT:-huggie}
  HUGGIEBOT_MODE: client
  HUGGIEBOT_PORT: ${HUGGIEBOT_PORT:-7447}
  HUGGIEBOT_CERTS: /certs
  HUGGIEBOT_LOG_LEVEL: ${HUGGIEBOT_LOG_LEVEL:-info}

x-service: &service
  network_mode: host
  restart: unless-stopped
  env_file: [huggiebot.env] # every other HUGGIEBOT_* setting, for every service
  stop_grace_period: 10s
  volumes:
    - certs:/certs:ro
  depends_on: &after-certs
    certs:
      condition: service_completed_successfully

x-core: &core
  <<: *service
  image: huggiebot-core:${HUGGIEBOT_TAG:-latest}
  build:
    <<: *build
    args:
      <<: *build-args
      EXTRAS: ""

x-sim-image: &sim-image
  image: huggiebot-sim:${HUGGIEBOT_TAG:-latest}
  build:
    <<: *build
    args:
      <<: *build-args
      EXTRAS: sim,train

x-tools-image: &tools-image
  image: huggiebot-tools:${HUGGIEBOT_TAG:-latest}
  build:
    <<: *build
    args:
      <<: *build-args
      EXTRAS: record,security

x-perception: &perception
  <<: *service
  image: huggiebot-perception:${HUGGIEBOT_TAG:-latest}
  build:
    <<: *build
    args:
      <<: *build-args
      EXTRAS: perception
  command: ["perception", "--model", "/models/gesture.onnx"]
  environment:
    <<: *bus
    HEALTHCHECK_SERVICE: perception
  volumes:
    - certs:/certs:ro
    - models:/models:ro

x-sensor-image: &sensor-image
  image: huggiebot-sensor:${HUGGIEBOT_TAG:-latest}
  build:
    <<: *build
    args:
      <<: *build-args
      EXTRAS: sensor

x-vision-image: &vision-image
  image: huggiebot-vision:${HUGGIEBOT_TAG:-latest}
  build:
    <<: *build
    args:
      <<: *build-args
      EXTRAS: vision,realsense
      APT_PACKAGES: libusb-1.0-0

x-face-image: &face-image # the face (with the voice's Debian packages) and the console
  image: huggiebot-face:${HUGGIEBOT_TAG:-latest}
  build:
    <<: *build
    args:
      <<: *build-args
      EXTRAS: face,console
      APT_PACKAGES: espeak-ng alsa-utils

x-face: &face
  <<: [*service, *face-image]
  command: ["face"]
  environment:
    <<: *bus
    HEALTHCHECK_SERVICE: face

services:
  # --- always: the certificates and the router ----------------------------------------------
  certs: # development certificates, made once (existing ones are kept); the CA's key stays
    # in the ca volume, which no service mounts, and the rest is copied into certs
    <<: *tools-image
    network_mode: host
    restart: "no"
    healthcheck: {disable: true}
    entrypoint: ["sh", "-c"]
    command:
      - >-
        huggiebot certs /ca --hosts localhost,127.0.0.1 &&
        cp /ca/*.pem /ca/*.key /certs/ && rm /certs/ca.key
    volumes:
      - ca:/ca
      - certs:/certs

  router:
    <<: *core
    command: ["router"]
    environment:
      <<: *bus
      HUGGIEBOT_MODE: router
      HEALTHCHECK_SERVICE: router

  # --- the services every profile runs --------------------------------------------------------
  perception: # on the robot, the model trained on its own torso (docs/deploy.md)
    <<: *perception
    profiles: [robot]

  perception-sim: # in simulation and replays, the default model (the model job makes it)
    <<: *perception
    profiles: [sim, replay]
    depends_on:
      <<: *after-certs
      model:
        condition: service_completed_successfully

  behavior:
    <<: *core
    profiles: [robot, sim, replay]
    command: ["behavior"]
    environment:
      <<: *bus
      HEALTHCHECK_SERVICE: behavior

  arms:
    <<: *core
    profiles: [robot, sim, replay]
    command: ["arms"]
    environment:
      <<: *bus
      HEALTHCHECK_SERVICE: arms

  # --- the pages: the robot's face and voice, and the operator's console (docs/face-and-console.md)
  face: # on the robot: http://127.0.0.1:8470/ for its screen's kiosk browser; the voice on ALSA
    <<: *face
    profiles: [robot]
    devices: ["/dev/snd:/dev/snd"]
    group_add: [audio]

  face-sim: # the same face, with no sound card needed (speaks silently if there is none); add
    # '--profile pages' to sim or replay (left out by default: on a 2-core machine the simulated
    # world, the MuJoCo arms and every service already share the cores)
    <<: *face
    profiles: [pages]

  console: # the operator's page at http://127.0.0.1:8471/ (another address needs a token)
    <<: [*service, *face-image]
    profiles: [robot, pages]
    command: ["console"]
    environment:
      <<: *bus
      HEALTHCHECK_SERVICE: console

  # --- robot: the hardware --------------------------------------------------------------------
  # The arm driver (identity arms-sim, keys driver/arms/*) is where a Kinova JACO bridge goes:
  # none exists yet, so the robot profile runs no arm driver and the arms service sends
  # nothing (and the arms, with no driver, stay as they are). docs/deploy.md, docs/arms.md.
  sensor:
    <<: [*service, *sensor-image]
    profiles: [robot]
    command: ["sensor", "--port", "/dev/huggiechest"]
    devices:
      - ${HUGGIEBOT_CHEST_DEVICE:-/dev/ttyACM0}:/dev/huggiechest
    group_add: [dialout]
    environment:
      <<: *bus
      HEALTHCHECK_SERVICE: sensor

  vision:
    <<: [*service, *vision-image]
    profiles: [robot]
    command: ["vision", "realsense"]
    volumes: # the RealSense re-enumerates on reset: the whole /dev, as Intel's own script does
      - certs:/certs:ro
      - /dev:/dev
    device_cgroup_rules: ["c 81:* rmw", "c 189:* rmw"]
    environment:
      <<: *bus
      HEALTHCHECK_SERVICE: vision

  # --- sim: the simulated world stands in for the hardware ------------------------------------
  model: # the default gesture model (simulated corpus) into the models volume, if none is there
    <<: *sim-image
    profiles: [sim, replay]
    network_mode: host
    restart: "no"
    healthcheck: {disable: true}
    command: ["synth", "model", "/models/gesture.onnx"]
    volumes:
      - models:/models

  world: # the visitors, the chest board (served on TCP), the depth camera, the ground truth
    <<: [*service, *sim-image]
    profiles: [sim]
    command: >-
      sim --world-only --board-listen 127.0.0.1:${HUGGIEBOT_BOARD_PORT:-7710}
      ${HUGGIEBOT_SIM_OPTIONS:-}
    environment:
      <<: *bus
      HEALTHCHECK_SERVICE: sim

  arms-sim: # two JACO arms and the visitor's body in MuJoCo, serving the arm driver's keys
    <<: [*service, *sim-image]
    profiles: [sim, replay]
    command: ["arms-sim"]
    environment:
      <<: *bus
      HEALTHCHECK_SERVICE: arms-sim

  sensor-sim: # the real sensor service, reading the world's chest board over TCP
    <<: [*service, *sensor-image]
    profiles: [sim]
    command: ["sensor", "--port", "socket://127.0.0.1:${HUGGIEBOT_BOARD_PORT:-7710}"]
    environment:
      <<: *bus
      HEALTHCHECK_SERVICE: sensor

  vision-sim: # the real vision service, on the world's depth frames
    <<: [*service, *vision-image]
    profiles: [sim]
    command: ["vision", "bus"]
    environment:
      <<: *bus
      HEALTHCHECK_SERVICE: vision

  # --- replay: a recording stands in for the sensor and vision --------------------------------
  replay:
    <<: [*service, *tools-image]
    profiles: [replay]
    restart: "no"
    healthcheck: {disable: true}
    command: >-
      replay /recordings/${HUGGIEBOT_REPLAY_FILE:-hug.mcap} --as sensor,vision
      ${HUGGIEBOT_REPLAY_OPTIONS:-}
    depends_on: # the listeners first, so the recording's opening is not played to nobody
      <<: *after-certs
      perception-sim: {condition: service_healthy}
      behavior: {condition: service_healthy}
      arms: {condition: service_healthy}
    environment:
      <<: *bus
    volumes:
      - certs:/certs:ro
      - recordings:/recordings:ro

  # --- record: the bus into the recordings volume (add to any profile) ------------------------
  record: # huggiebot-<robot>-<time>.mcap unless HUGGIEBOT_RECORD_OPTIONS says -o NAME
    <<: [*service, *tools-image]
    profiles: [record]
    restart: "no" # a restart would start a file of its own; one run, one recording
    healthcheck: {disable: true}
    working_dir: /recordings
    command: record --quiet ${HUGGIEBOT_RECORD_OPTIONS:-}
    environment:
      <<: *bus
    volumes:
      - certs:/certs:ro
      - recordings:/recordings

volumes:
  ca:
  certs:
  models:
  recordings:
