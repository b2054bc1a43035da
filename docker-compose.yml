# SMIL Studio past one machine: the robot side, a trainer worker and PostgreSQL.
#
#   cp .env.example .env      # then set SMIL_TOKEN and POSTGRES_PASSWORD to secrets of your own
#   docker compose up         # the page: http://localhost:8000/?token=<SMIL_TOKEN>
#
# A GPU for the trainer: `docker compose -f docker-compose.yml -f docker-compose.gpu.yml up`.
# A real Create 2 instead of the simulator: docs/deploy.md (the serial port and the camera
# passed through to `app`). What crosses the network: the page's port and the token.
services:
  db:
    image: postgres:16
    environment:
      POSTGRES_USER: smil
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}
      POSTGRES_DB: smil
    volumes:
      - db:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U smil -d smil"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped

  app:  # the robot side: the page, the camera, teleop, recording, the catalog
    build: .
    image: smil-studio
    command: ["smil", "serve", "--robot", "sim", "--map", "floor3", "--host", "0.0.0.0",
              "--port", "8000", "--data", "/data", "--jobs", "worker", "--name", "app"]
    environment:
      SMIL_TOKEN: ${SMIL_TOKEN:?set SMIL_TOKEN in .env}
      SMIL_DATABASE_URL: postgresql+psycopg://smil:${POSTGRES_PASSWORD}@db:5432/smil
    ports:
      - "${SMIL_PORT:-8000}:8000"
    volumes:
      - data:/data
    depends_on:
      db:
        condition: service_healthy
    restart: unless-stopped

  trainer:  # claims the jobs the page queues (training, evaluation, DART estimates)
    image: smil-studio
    command: ["smil", "worker", "--server", "http://app:8000", "--data", "/worker-data",
              "--name", "trainer"]
    environment:
      SMIL_TOKEN: ${SMIL_TOKEN:?set SMIL_TOKEN in .env}
    volumes:
      - worker-data:/worker-data
    depends_on:
      - app
    restart: unless-stopped

volumes:
  db:
  data:
  worker-data:
