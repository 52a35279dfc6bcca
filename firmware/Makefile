# kinetrack reference firmware.
#   make host-test   build the core with the system compiler and run its host tests
#   make image       Cortex-M3 image for QEMU's mps2-an385 (needs arm-none-eabi-gcc + newlib)
#   make size        arm-none-eabi-size of the image
#   make run-qemu    run the image, serial on a host pty (path printed by QEMU)
# Outputs go to build/ (host/ and mps2-an385/).

CC ?= cc
HOST_CFLAGS ?= -std=c99 -O2 -g -Wall -Wextra -Werror -pedantic -fsanitize=address,undefined
VECTORS ?= ../tests/vectors
B := build/host

CORE_SRC := core/thesis.c core/crc16.c core/imu_frame.c drivers/icm42688.c drivers/spi_regbus.c
TEST_SUPPORT := tests/harness.c tests/vectors.c tests/mock_hal.c tests/mock_bus.c
HOST_TESTS := test_thesis test_imu_frame test_icm42688
INC := -Iinclude -Itests

.PHONY: host-test host-tools image size run-qemu clean

$(B)/%: tests/%.c $(CORE_SRC) $(TEST_SUPPORT) $(wildcard include/*.h tests/*.h)
	@mkdir -p $(B)
	$(CC) $(HOST_CFLAGS) $(INC) -o $@ $< $(CORE_SRC) $(TEST_SUPPORT)

$(B)/stream: tools/stream.c $(CORE_SRC) $(wildcard include/*.h)
	@mkdir -p $(B)
	$(CC) $(HOST_CFLAGS) -Iinclude -o $@ tools/stream.c $(CORE_SRC)

host-tools: $(B)/stream

host-test: $(addprefix $(B)/,$(HOST_TESTS)) host-tools
	@set -e; for t in $(HOST_TESTS); do ./$(B)/$$t $(VECTORS); done

include board/mps2-an385/board.mk

clean:
	rm -rf build
