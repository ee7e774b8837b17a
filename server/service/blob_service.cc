#include "server/service/blob_service.h"

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "server/service/convert.h"
#include "server/service/grpc_status.h"

namespace cloudgi {
namespace {

absl::Status FindMissing(const Cas& cas, const v1::FindMissingBlobsRequest& req,
                         v1::FindMissingBlobsResponse* resp) {
  if (req.digests_size() > kMaxDigestsPerRequest) {
    return absl::InvalidArgumentError(absl::StrCat("FindMissingBlobs: ", req.digests_size(),
                                                   " digests, limit ", kMaxDigestsPerRequest));
  }
  for (const v1::Digest& d : req.digests()) {
    if (!IsValidHash(d.hash()) || d.size() < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("FindMissingBlobs: digest '", d.hash(), "/", d.size(), "' is malformed"));
    }
    if (!cas.Has(FromProto(d))) *resp->add_missing() = d;
  }
  return absl::OkStatus();
}

absl::Status CheckChunk(const v1::WriteBlobChunk& chunk, const v1::Digest& first) {
  if (static_cast<int64_t>(chunk.data().size()) > kMaxChunkBytes) {
    return absl::InvalidArgumentError(absl::StrCat("blob ", first.hash(), ": chunk of ",
                                                   chunk.data().size(), " bytes, limit ",
                                                   kMaxChunkBytes));
  }
  if (chunk.has_digest() &&
      (chunk.digest().hash() != first.hash() || chunk.digest().size() != first.size())) {
    return absl::InvalidArgumentError(
        absl::StrCat("blob ", first.hash(), ": a later chunk names another digest"));
  }
  return absl::OkStatus();
}

// Consumes the whole stream; the blob is visible only when Commit verifies it.
absl::Status Write(const Cas& cas, grpc::ServerReader<v1::WriteBlobChunk>* reader,
                   v1::WriteBlobResponse* resp) {
  v1::WriteBlobChunk chunk;
  if (!reader->Read(&chunk)) return absl::InvalidArgumentError("WriteBlob: empty stream");
  const v1::Digest first = chunk.digest();
  ASSIGN_OR_RETURN(std::unique_ptr<BlobWriter> writer,
                   cas.NewWriter(FromProto(first), kMaxBlobBytes));
  bool finished = false;
  do {
    if (finished) {
      return absl::InvalidArgumentError(
          absl::StrCat("blob ", first.hash(), ": chunk after finish"));
    }
    RETURN_IF_ERROR(CheckChunk(chunk, first));
    RETURN_IF_ERROR(writer->Append(chunk.offset(), chunk.data()));
    finished = chunk.finish();
  } while (reader->Read(&chunk));
  if (!finished) {
    return absl::InvalidArgumentError(
        absl::StrCat("blob ", first.hash(), ": stream ended without a finish chunk"));
  }
  RETURN_IF_ERROR(writer->Commit());
  *resp->mutable_digest() = first;
  resp->set_committed_size(first.size());
  return absl::OkStatus();
}

absl::Status Read(const Cas& cas, grpc::ServerContext* ctx, const v1::ReadBlobRequest& req,
                  grpc::ServerWriter<v1::ReadBlobChunk>* writer) {
  ASSIGN_OR_RETURN(std::unique_ptr<BlobReader> blob, cas.OpenBlob(FromProto(req.digest())));
  if (req.offset() < 0 || req.offset() > blob->size() || req.limit() < 0) {
    return absl::OutOfRangeError(absl::StrCat("blob ", req.digest().hash(), ": offset ",
                                              req.offset(), " / limit ", req.limit(),
                                              " outside 0..", blob->size()));
  }
  const int64_t end =
      req.limit() == 0 ? blob->size() : std::min(blob->size(), req.offset() + req.limit());
  for (int64_t off = req.offset(); off < end; off += kMaxChunkBytes) {
    if (ctx->IsCancelled()) return absl::CancelledError("ReadBlob cancelled by the client");
    ASSIGN_OR_RETURN(std::string data, blob->Read(off, std::min(kMaxChunkBytes, end - off)));
    v1::ReadBlobChunk chunk;
    chunk.set_offset(off);
    chunk.set_data(std::move(data));
    if (!writer->Write(chunk)) return absl::CancelledError("ReadBlob: client went away");
  }
  return absl::OkStatus();
}

}  // namespace

grpc::Status BlobServiceImpl::FindMissingBlobs(grpc::ServerContext*,
                                               const v1::FindMissingBlobsRequest* req,
                                               v1::FindMissingBlobsResponse* resp) {
  return ToGrpcStatus(FindMissing(store_->cas(), *req, resp));
}

grpc::Status BlobServiceImpl::WriteBlob(grpc::ServerContext*,
                                        grpc::ServerReader<v1::WriteBlobChunk>* reader,
                                        v1::WriteBlobResponse* resp) {
  return ToGrpcStatus(Write(store_->cas(), reader, resp));
}

grpc::Status BlobServiceImpl::ReadBlob(grpc::ServerContext* ctx, const v1::ReadBlobRequest* req,
                                       grpc::ServerWriter<v1::ReadBlobChunk>* writer) {
  return ToGrpcStatus(Read(store_->cas(), ctx, *req, writer));
}

}  // namespace cloudgi
