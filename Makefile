# screw_calib developer entry points. Every target that starts a ROS node runs with the
# project's loopback-only Fast DDS profile.

PYTHON ?= $(shell command -v python3.11 || command -v python3.12 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

export FASTRTPS_DEFAULT_PROFILES_FILE := $(CURDIR)/config/fastdds_loopback.xml
export RMW_IMPLEMENTATION := rmw_fastrtps_cpp
ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))
export ROS_DOMAIN_ID

.PHONY: venv demo test bench bench-accuracy bench-identify bench-live bench-real bench-report \
	bench-soak lint clean

venv: $(STAMP)

$(STAMP): requirements.txt requirements-test.txt setup.py package.xml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet 'setuptools<80' wheel
	$(BIN)/python -m pip install --quiet -r requirements-test.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation --use-pep517 -e .
	touch $(STAMP)

# Sensor and arm error profile of the mock arm: none | ideal | industrial | consumer | hobby.
IMU_PROFILE ?= none

# Writes demo_output/: calibration.yaml, robot.urdf, report.md, report.html (open it in a
# browser), the bag and the mock arm's ground truth.
demo: venv
	$(BIN)/screw-calib calibrate --mock --output demo_output --overwrite --exit-after-calibration \
		--mock-param imu_profile:=$(IMU_PROFILE)
	@test -s demo_output/report.html && echo 'demo: open demo_output/report.html in a browser'

test: venv
	$(BIN)/python -m pytest -q test

bench: venv
	$(BIN)/python benchmarks/bench_kinematics.py

bench-accuracy: venv
	$(BIN)/python benchmarks/bench_accuracy.py

bench-identify: venv
	$(BIN)/python benchmarks/bench_identify_speed.py

bench-live: venv
	$(BIN)/python benchmarks/bench_live.py

bench-real: venv
	$(BIN)/python benchmarks/bench_real.py

bench-report: venv
	$(BIN)/python benchmarks/bench_report.py

bench-soak: venv
	$(BIN)/python benchmarks/bench_soak.py

lint: venv
	$(BIN)/python -m flake8 screw_calib test benchmarks
	$(BIN)/python -m pydocstyle --convention=pep257 --add-ignore=D100,D104,D212 screw_calib

clean:
	rm -rf $(VENV) build install log bench-results demo_output
