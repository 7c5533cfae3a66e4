#pragma once
#include <stdio.h>
#define DEBUG_PRINT(fmt, ...) printf("%s: " fmt, DEBUG_MODULE, ##__VA_ARGS__)
