#pragma once
#include <string>

namespace caisson {

enum class Backend { Cpu, Cuda };
enum class Precision { Double, Float, Half };  // Half: binary16 storage, float arithmetic (fluid/half.hpp)

std::string to_string(Backend b);
std::string to_string(Precision p);
Backend parse_backend(const std::string& s);      // throws InputError
Precision parse_precision(const std::string& s);  // throws InputError

// True when this build has the CUDA backend and a CUDA device is visible.
bool cuda_compiled();
bool cuda_device_available();
// Name of the device a backend runs on ("AMD EPYC ... (2 threads)", "NVIDIA H100 80GB HBM3").
std::string device_name(Backend b);
// Throws CapabilityError (exit code 4) when the backend cannot run here.
void require_backend(Backend b);

}  // namespace caisson
