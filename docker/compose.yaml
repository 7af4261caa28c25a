# A 2 x 2 grid of swell-server cells on one host.
#   docker compose -f docker/compose.yaml up --build
# Clients: swell-client --connect 127.0.0.1:4431 --cert <(docker compose -f docker/compose.yaml cp cell-0-0:/data/cert.der -)
# (see the README, "A grid of servers"). Health: curl localhost:8081/healthz ... 8084.

x-cell: &cell
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: swell-server:dev
  stop_signal: SIGTERM
  stop_grace_period: 15s
  secrets: [grid_secret]
  healthcheck:
    test: ["CMD", "bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /healthz HTTP/1.0\\r\\n\\r\\n' >&3 && grep -q '200 OK' <&3"]
    interval: 5s
    timeout: 2s
    retries: 3

services:
  cell-0-0:
    <<: *cell
    hostname: cell-0-0
    command:
      - --scene
      - /opt/swell/scenes/open_ocean.toml
      - --grid
      - /etc/swell/grid.toml
      - --cell
      - "0,0"
      - --grid-secret-file
      - /run/secrets/grid_secret
      - --cert-out
      - /data/cert.der
    ports:
      - "4431:4433/udp"
      - "8081:8080/tcp"
    volumes:
      - ./grid-2x2.toml:/etc/swell/grid.toml:ro
      - cell-0-0-data:/data

  cell-1-0:
    <<: *cell
    hostname: cell-1-0
    command:
      - --scene
      - /opt/swell/scenes/open_ocean.toml
      - --grid
      - /etc/swell/grid.toml
      - --cell
      - "1,0"
      - --grid-secret-file
      - /run/secrets/grid_secret
      - --cert-out
      - /data/cert.der
    ports:
      - "4432:4433/udp"
      - "8082:8080/tcp"
    volumes:
      - ./grid-2x2.toml:/etc/swell/grid.toml:ro
      - cell-1-0-data:/data

  cell-0-1:
    <<: *cell
    hostname: cell-0-1
    command:
      - --scene
      - /opt/swell/scenes/open_ocean.toml
      - --grid
      - /etc/swell/grid.toml
      - --cell
      - "0,1"
      - --grid-secret-file
      - /run/secrets/grid_secret
      - --cert-out
      - /data/cert.der
    ports:
      - "4433:4433/udp"
      - "8083:8080/tcp"
    volumes:
      - ./grid-2x2.toml:/etc/swell/grid.toml:ro
      - cell-0-1-data:/data

  cell-1-1:
    <<: *cell
    hostname: cell-1-1
    command:
      - --scene
      - /opt/swell/scenes/open_ocean.toml
      - --grid
      - /etc/swell/grid.toml
      - --cell
      - "1,1"
      - --grid-secret-file
      - /run/secrets/grid_secret
      - --cert-out
      - /data/cert.der
    ports:
      - "4434:4433/udp"
      - "8084:8080/tcp"
    volumes:
      - ./grid-2x2.toml:/etc/swell/grid.toml:ro
      - cell-1-1-data:/data

secrets:
  grid_secret:
    file: ./grid-secret.dev

volumes:
  cell-0-0-data: {}
  cell-1-0-data: {}
  cell-0-1-data: {}
  cell-1-1-data: {}
