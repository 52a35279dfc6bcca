# Cortex-M3 image for QEMU's mps2-an385 (included by firmware/Makefile).
ARM_CC ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
QEMU ?= qemu-system-arm
PYTHON ?= $(abspath ../.venv/bin/python)
BOARD_DIR := board/mps2-an385
AB := build/mps2-an385
# the scenario the synthetic ADC replays (see tools/make_sensor_table.py)
SCENARIO ?= walking
SEED ?= 3
SCENARIO_OPTIONS ?= {"rest_s": 2.0, "walk_s": 6.0, "stand_s": 1.0, "n_turns": 0}

ARM_CFLAGS := -mcpu=cortex-m3 -mthumb -std=c99 -Os -g -Wall -Wextra -Werror \
	-ffunction-sections -fdata-sections -ffreestanding -Iinclude -I$(BOARD_DIR)
ARM_LDFLAGS := -T $(BOARD_DIR)/linker.ld -nostartfiles -Wl,--gc-sections \
	--specs=nano.specs --specs=nosys.specs -Wl,-Map=$(AB)/kinetrack-fw.map
ARM_SRC := $(BOARD_DIR)/startup.c $(BOARD_DIR)/board.c $(BOARD_DIR)/adc_table.c \
	$(BOARD_DIR)/main.c core/thesis.c
QEMU_ARGS := -M mps2-an385 -display none -kernel $(AB)/kinetrack-fw.elf \
	-semihosting-config enable=on,target=native

# Rebuild the table when the scenario arguments change.
TABLE_ARGS := $(SCENARIO) $(SEED) $(SCENARIO_OPTIONS)
$(AB)/table.args: FORCE
	@mkdir -p $(AB)
	@echo '$(TABLE_ARGS)' | cmp -s - $@ || echo '$(TABLE_ARGS)' > $@

$(AB)/sensor_table.c: tools/make_sensor_table.py $(AB)/table.args
	@mkdir -p $(AB)
	$(PYTHON) tools/make_sensor_table.py --scenario $(SCENARIO) --seed $(SEED) \
		--options '$(SCENARIO_OPTIONS)' --out $@

$(AB)/kinetrack-fw.elf: $(ARM_SRC) $(AB)/sensor_table.c $(wildcard include/*.h $(BOARD_DIR)/*.h) $(BOARD_DIR)/linker.ld
	@mkdir -p $(AB)
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_LDFLAGS) -o $@ $(ARM_SRC) $(AB)/sensor_table.c

image: $(AB)/kinetrack-fw.elf

size: image
	$(ARM_SIZE) $(AB)/kinetrack-fw.elf

# Serial on a new host pty (QEMU prints "char device redirected to /dev/pts/N"); the MCU waits
# (-S) until you type `cont` at the (qemu) prompt, so start `kinetrack record` first.
run-qemu: image
	$(QEMU) $(QEMU_ARGS) -chardev pty,id=ser0 -serial chardev:ser0 -monitor stdio -S

# Deterministic run for the cycle counts: one instruction = 2^6 ns of emulated time.
run-icount: image
	$(QEMU) $(QEMU_ARGS) -icount shift=6,sleep=on -serial file:$(AB)/icount-serial.bin -monitor none

.PHONY: image size run-qemu run-icount FORCE
FORCE:

# --- the modern-IMU variant: ICM-42688-P driver + framed IMU format ---------------------------
IMU_DEVICE ?= modern-imu
IMU_ARGS := $(SCENARIO) $(SEED) $(SCENARIO_OPTIONS) $(IMU_DEVICE)
$(AB)/imu_table.args: FORCE
	@mkdir -p $(AB)
	@echo '$(IMU_ARGS)' | cmp -s - $@ || echo '$(IMU_ARGS)' > $@

$(AB)/imu_table.c: tools/make_sensor_table.py $(AB)/imu_table.args
	$(PYTHON) tools/make_sensor_table.py --format imu --device $(IMU_DEVICE) --scenario $(SCENARIO) \
		--seed $(SEED) --options '$(SCENARIO_OPTIONS)' --out $@

ARM_IMU_SRC := $(BOARD_DIR)/startup.c $(BOARD_DIR)/board.c $(BOARD_DIR)/imu_emul.c \
	$(BOARD_DIR)/main_imu.c tests/mock_bus.c drivers/icm42688.c core/imu_frame.c core/crc16.c

$(AB)/kinetrack-fw-imu.elf: $(ARM_IMU_SRC) $(AB)/imu_table.c $(wildcard include/*.h tests/*.h $(BOARD_DIR)/*.h) $(BOARD_DIR)/linker.ld
	@mkdir -p $(AB)
	$(ARM_CC) $(ARM_CFLAGS) -Itests $(subst kinetrack-fw.map,kinetrack-fw-imu.map,$(ARM_LDFLAGS)) \
		-o $@ $(ARM_IMU_SRC) $(AB)/imu_table.c

image-imu: $(AB)/kinetrack-fw-imu.elf

size-imu: image-imu
	$(ARM_SIZE) $(AB)/kinetrack-fw-imu.elf

run-icount-imu: image-imu
	$(QEMU) -M mps2-an385 -display none -kernel $(AB)/kinetrack-fw-imu.elf \
		-semihosting-config enable=on,target=native -icount shift=6,sleep=on \
		-serial file:$(AB)/icount-imu-serial.bin -monitor none

.PHONY: image-imu size-imu run-icount-imu
