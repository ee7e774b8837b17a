// Shared GLSL definitions (included by every shader).
#ifndef CLOUDGI_COMMON_GLSL
#define CLOUDGI_COMMON_GLSL
const float kPi = 3.14159265358979;
#endif
