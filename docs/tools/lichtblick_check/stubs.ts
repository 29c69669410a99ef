export function parseFlatbufferSchema(): never { throw new Error("flatbuffer: not used here"); }
export function parseProtobufSchema(): never { throw new Error("protobuf: not used here"); }
