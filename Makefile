# Every target sets itself up on a fresh Debian machine: the virtual environment, the Python
# packages and (when run as root) the system packages. Re-running skips what is already done.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.mailbot-installed
# Debian packages the project needs: python3-venv so that a Debian python3 can make the virtual
# environment; Tesseract with its English and Spanish models for reading doorplates; espeak-ng for
# the robot's announcements; chromium for the web page's tests (Playwright drives it).
SYSTEM_PACKAGES := python3-venv tesseract-ocr tesseract-ocr-eng tesseract-ocr-spa espeak-ng chromium openssl
DEMO_OUT := out/demo

.PHONY: all setup system-packages test test-stress lint format demo bench clean

all: test

system-packages:
	@missing=""; for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  else echo "warning: missing system packages:$$missing (run make as root, or apt-get install them)"; fi; \
	fi

$(STAMP): pyproject.toml
	$(MAKE) system-packages
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,cluster]'
	touch $(STAMP)

setup: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

test: $(STAMP) lint
	$(BIN)/python -m pytest -q

# The whole suite three times in a row while two busy loops load both cores: tests that wait
# for events with a bound pass; tests that race (a fixed sleep, timing taken on the wrong side)
# fail here first.
test-stress: $(STAMP)
	@pids=""; for i in 1 2; do $(BIN)/python -c 'while True: pass' & pids="$$pids $$!"; done; \
	trap 'kill $$pids 2>/dev/null' EXIT INT TERM; \
	for run in 1 2 3; do echo "== run $$run of 3, both cores loaded"; \
	  $(BIN)/python -m pytest -q -p no:cacheprovider || exit 1; done

demo: $(STAMP)
	$(BIN)/mailbot simulate --to "María Núñez" --out $(DEMO_OUT)/simulate
	$(BIN)/mailbot sim dataset --kind texture --frames 12 --seed 1 --out $(DEMO_OUT)/train
	$(BIN)/mailbot sim dataset --kind texture --frames 6 --seed 2 --out $(DEMO_OUT)/test
	$(BIN)/mailbot texture report \
	  --class floor=$(DEMO_OUT)/train/floor --class ceiling=$(DEMO_OUT)/train/ceiling \
	  --test floor=$(DEMO_OUT)/test/floor --test ceiling=$(DEMO_OUT)/test/ceiling \
	  --out $(DEMO_OUT)/report

bench: $(STAMP)
	$(BIN)/python bench/cli_startup.py
	$(BIN)/python bench/driver.py
	$(BIN)/python bench/haralick.py
	$(BIN)/python bench/loo.py
	$(BIN)/python bench/perception.py
	$(BIN)/python bench/ocr.py
	$(BIN)/python bench/render.py
	$(BIN)/python bench/mission.py
	$(BIN)/python bench/signals.py
	$(BIN)/python bench/stop.py
	$(BIN)/python bench/memory.py
	$(BIN)/python bench/image_files.py
	$(BIN)/python bench/bad_input.py
	$(BIN)/python bench/daemon.py
	$(BIN)/python bench/api.py
	$(BIN)/python bench/recording.py
	$(BIN)/python bench/replay.py

clean:
	rm -rf $(VENV) out build *.egg-info .pytest_cache .ruff_cache .hypothesis
