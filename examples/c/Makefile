# Build the example controller against the generated C of a model.
#
#   hybrid-collision codegen solo12 -o build/solo12     # or hc.generate_c(model, "build/solo12")
#   make GEN_DIR=build/solo12 run
#
# GEN_DIR: folder holding the generated <MODEL>.c and <MODEL>.h; MODEL: their prefix;
# OUT: the program to build. The generated file is compiled with the program (no library needed);
# keep IEEE semantics: no -ffast-math (the code's NaN/inf input check relies on it).

GEN_DIR ?= build/solo12
MODEL   ?= solo12
OUT     ?= controller_example
CC      ?= cc
CFLAGS  ?= -std=c89 -pedantic-errors -Wall -Wextra -Werror -O2
LDLIBS  ?= -lm

$(OUT): controller_example.c $(GEN_DIR)/$(MODEL).c $(GEN_DIR)/$(MODEL).h
	$(CC) $(CFLAGS) -I$(GEN_DIR) -o $@ controller_example.c $(GEN_DIR)/$(MODEL).c $(LDLIBS)

run: $(OUT)
	$(abspath $(OUT))

clean:
	rm -f $(OUT)

.PHONY: run clean
