// BlobService (design §3): FindMissingBlobs, WriteBlob (chunked, verified), ReadBlob.
#ifndef CLOUDGI_SERVER_SERVICE_BLOB_SERVICE_H_
#define CLOUDGI_SERVER_SERVICE_BLOB_SERVICE_H_

#include "cloudgi/v1/blob.grpc.pb.h"
#include "server/store/store.h"

namespace cloudgi {

inline constexpr int64_t kMaxChunkBytes = 1 << 20;  // per WriteBlob/ReadBlob chunk
inline constexpr int64_t kMaxBlobBytes = 2ll << 30;
inline constexpr int kMaxDigestsPerRequest = 100000;

class BlobServiceImpl final : public v1::BlobService::Service {
 public:
  explicit BlobServiceImpl(Store* store) : store_(store) {}

  grpc::Status FindMissingBlobs(grpc::ServerContext* ctx, const v1::FindMissingBlobsRequest* req,
                                v1::FindMissingBlobsResponse* resp) override;
  grpc::Status WriteBlob(grpc::ServerContext* ctx, grpc::ServerReader<v1::WriteBlobChunk>* reader,
                         v1::WriteBlobResponse* resp) override;
  grpc::Status ReadBlob(grpc::ServerContext* ctx, const v1::ReadBlobRequest* req,
                        grpc::ServerWriter<v1::ReadBlobChunk>* writer) override;

 private:
  Store* store_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_SERVICE_BLOB_SERVICE_H_
