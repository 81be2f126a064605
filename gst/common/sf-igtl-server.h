/* A small OpenIGTLink TRANSFORM server for the side streams of armsynthsrc (docs/pose-streams.md
 * "OpenIGTLink server"): listens on 127.0.0.1, accepts any number of clients in its own thread,
 * and sends each frame's poses to every client without ever blocking the caller. A client
 * whose socket buffer is full misses whole frames (never part of a message); a client that
 * disconnects is dropped at the next send. Built only with OpenIGTLink (HAVE_IGTL). */
#pragma once

#if HAVE_IGTL

#include <gio/gio.h>
#include <igtlTimeStamp.h>
#include <igtlTransformMessage.h>

#include <atomic>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace sf {

struct IgtlTransform {
  std::string device; /* OpenIGTLink device name (at most 20 characters) */
  double matrix[16];  /* row-major 4x4, parent -> device, mm */
  double unix_time;   /* time stamp, seconds since 1970 (OpenIGTLink convention) */
};

struct IgtlServerStats {
  guint64 accepted = 0;       /* clients accepted since start */
  guint64 frames_sent = 0;    /* (client, frame) batches written completely or started */
  guint64 frames_dropped = 0; /* (client, frame) batches dropped: the client was not reading */
  guint64 disconnects = 0;    /* clients removed after a send error */
  guint clients = 0;          /* connected now */
};

class IgtlPoseServer {
public:
  IgtlPoseServer() = default;
  ~IgtlPoseServer() { stop(); }
  IgtlPoseServer(const IgtlPoseServer &) = delete;
  IgtlPoseServer &operator=(const IgtlPoseServer &) = delete;

  /* Binds 127.0.0.1:port (0 = a free port chosen by the system) and starts accepting.
   * Returns false with *err when the port cannot be bound (e.g. in use). */
  bool start(int port, std::string *err);
  /* Stops accepting, closes every client, joins the thread; safe to call twice. */
  void stop();
  /* The bound port, -1 when not started. */
  int port() const { return port_; }
  /* Packs the transforms as one TRANSFORM message each and queues them as one batch to every
   * client; never blocks. Returns the number of clients the batch was dropped for. */
  guint send(const std::vector<IgtlTransform> &transforms);
  IgtlServerStats stats() const;

private:
  struct Client {
    GSocket *socket = nullptr;
    std::vector<char> pending; /* unsent tail of the last batch (keeps message framing) */
    size_t pending_off = 0;
  };
  void acceptLoop();
  /* Writes as much of the client's pending tail as the socket takes; false on a fatal error. */
  bool flush(Client &c, std::string *why);

  GSocket *listener_ = nullptr;
  GCancellable *cancel_ = nullptr;
  std::thread thread_;
  int port_ = -1;
  mutable std::mutex mu_; /* clients_ and stats_ */
  std::vector<Client> clients_;
  IgtlServerStats stats_;
  std::vector<char> batch_; /* reused between frames */
  igtl::TimeStamp::Pointer ts_;
};

} // namespace sf

#endif
