# hexwire: `make run` (the main job) and `make test` (every test). Every target that needs tools
# runs `setup` first, which installs them idempotently on a fresh machine.
SHELL := /bin/bash
.DEFAULT_GOAL := help

VENV       := .venv
PY         := $(VENV)/bin/python
BUILD      := build
GEN        := $(BUILD)/generated
SUDO       := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
APT_PKGS   := gcc-avr avr-libc binutils-avr libcmocka-dev pkg-config make gcc
APT_PKGS   += chromium  # the console's browser test (headless, driven over its DevTools pipe)
APT_PKGS   += simavr libsimavr-dev  # the AVR images run under simavr (firmware/hil/, the SPI interrupt budget)
APT_PKGS   += faketime  # libfaketime: the edge with its clock at 1970 (tests/test_offline_clock.py)
SCHEMAS    := $(wildcard schemas/*.json)

# ---- set-up --------------------------------------------------------------------------------
.PHONY: setup apt venv toxiproxy
setup: apt venv toxiproxy

apt: $(BUILD)/.apt-stamp
$(BUILD)/.apt-stamp: Makefile
	@missing=$$(for p in $(APT_PKGS); do dpkg-query -W -f='$${Status}\n' $$p 2>/dev/null | grep -q "install ok installed" || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "setup: installing apt packages:" $$missing; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing >/dev/null; \
	fi
	@mkdir -p $(BUILD) && touch $@

venv: $(VENV)/.stamp
$(VENV)/.stamp: pyproject.toml
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	@$(PY) -m pip install -q --upgrade pip
	@$(PY) -m pip install -q -e '.[test]'
	@touch $@

# the link rig's fault proxy (tests/link_rig/), built from the Go module proxy; the version is in the path,
# so a new version builds once and an existing binary costs nothing
TOXIPROXY_VERSION := v2.11.0
TOXIPROXY := $(BUILD)/toxiproxy/$(TOXIPROXY_VERSION)/toxiproxy-server
toxiproxy: $(TOXIPROXY)
$(TOXIPROXY):
	@command -v go >/dev/null || { echo "setup: toxiproxy needs Go (https://go.dev/dl/) on PATH"; exit 1; }
	@echo "setup: building toxiproxy $(TOXIPROXY_VERSION) into $(@D)"
	@mkdir -p $(@D)/gobin
	@GOBIN=$(abspath $(@D))/gobin GOTOOLCHAIN=local GOFLAGS=-buildvcs=false \
	  go install github.com/Shopify/toxiproxy/v2/cmd/server@$(TOXIPROXY_VERSION)
	@mv $(@D)/gobin/server $@ && rmdir $(@D)/gobin

# ---- generated C view of schemas/ ----------------------------------------------------------
$(GEN)/.stamp: $(SCHEMAS) schemas/gen_c.py
	@python3 schemas/gen_c.py $(GEN)
	@touch $@
$(GEN)/hw_messages.c $(GEN)/hw_messages.h $(GEN)/hw_schema.h: $(GEN)/.stamp ;

# ---- firmware (ATmega1284P) ----------------------------------------------------------------
include firmware/firmware.mk

# ---- the main job: the simulated robot with edge, brain, recorder and ops console ---------------
# FIRMWARE=avr: the simulator runs the AVR images (build/firmware/*.elf) under simavr, built first
FIRMWARE ?= host
RUN_DEPS := setup host-libs $(if $(filter avr,$(FIRMWARE)),hil-lib)
.PHONY: run
run: $(RUN_DEPS)
	@$(VENV)/bin/hexwire run --firmware $(FIRMWARE) $(RUN_ARGS)

# ---- tests -----------------------------------------------------------------------------------
.PHONY: test test-c test-py
test: setup test-c test-py

test-c: setup host-tests host-libs
	@set -o pipefail; for t in $(HOST_TESTS); do echo "== $$t"; $$t schemas/vectors/frames.txt 2>&1 | grep -vE '^\[ +(RUN|OK) +\]' || exit 1; done

test-py: setup host-libs firmware hil-lib hil-faults
	@$(PY) -m pytest -q

# ---- golden recordings: the simulated robot through the mazes of mazes/, on the virtual clock ------
GOLDEN_MAZES := corridor l-turn training corridor-bar
.PHONY: recordings
recordings: setup host-libs
	@for m in $(GOLDEN_MAZES); do \
	  $(VENV)/bin/hexwire scenario mazes/$$m.maze --seed 0 --record recordings/$$m.mcap || exit 1; \
	done
	@ls -l recordings/*.mcap

# after an intended change of any part: remake the goldens, replay each (its figures, to review), then commit them
.PHONY: bless
bless: recordings
	@for m in $(GOLDEN_MAZES); do $(VENV)/bin/hexwire replay recordings/$$m.mcap --check || exit 1; done
	@git status --short recordings/

# ---- a wheel for installing elsewhere: package data and the firmware built here (setup.py) ------------
.PHONY: wheel
wheel: setup host-libs hil-lib $(FIRMWARE_IMAGES)
	@$(PY) -m pip wheel . --no-deps --no-build-isolation -q -w $(BUILD)/dist
	@ls -l $(BUILD)/dist/*.whl

.PHONY: clean help
clean:
	rm -rf $(BUILD)

help:
	@echo "make run       the simulated robot, edge, brain, recorder and the ops console (RUN_ARGS=\"--maze FILE\")"
	@echo "               FIRMWARE=avr: the AVR images under simavr (builds them first)"
	@echo "make test      every test (C and Python); installs what it needs first"
	@echo "make firmware  AVR images for the ATmega1284P in build/firmware/, with flash and RAM use"
	@echo "make setup     apt packages, the .venv and toxiproxy for the link rig (idempotent)"
	@echo "make wheel     build/dist/hexwire-*.whl: pip install it anywhere (README \"Installing hexwire elsewhere\")"
	@echo "make recordings  remake the golden recordings in recordings/ (then review and commit them)"
	@echo "make bless     make recordings, then replay each with --check and print its figures to review"
