#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include "parallel/communicator.hpp"

namespace caisson {

namespace {
class SerialCommunicator final : public Communicator {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  int local_rank() const override { return 0; }
  void sum(double*, size_t) const override {}
  void max(double*, size_t) const override {}
  void min(double*, size_t) const override {}
  bool any(bool v) const override { return v; }
  bool any_failed(bool failed, double, int, const std::string&) const override { return failed; }
  void broadcast(std::string&, int) const override {}
  std::vector<std::string> gather(const std::string& mine, int) const override { return {mine}; }
  void barrier() const override {}
  void exchange(const std::vector<Send>& sends, const std::vector<Recv>& recvs) const override {
    // Every message is to this rank: the k-th send fills the k-th receive.
    if (sends.size() != recvs.size()) throw std::logic_error("serial exchange: sends and receives differ in number");
    for (size_t k = 0; k < sends.size(); ++k) {
      if (sends[k].bytes != recvs[k].bytes) throw std::logic_error("serial exchange: message sizes differ");
      if (sends[k].bytes) std::memcpy(recvs[k].data, sends[k].data, sends[k].bytes);
    }
  }
  std::string describe() const override { return "serial"; }
  [[noreturn]] void abort(int code) const override { std::exit(code); }
};
}  // namespace

const Communicator& serial_communicator() {
  static const SerialCommunicator c;
  return c;
}

}  // namespace caisson
