export declare const TWO_32 = 4294967296;
/** Floor division `a // b` for integers `a`, `b > 0` below 2^53: the float quotient,
 * floored, then corrected by the exact remainder. */
export declare function floorDiv(a: number, b: number): number;
/** `bitlength(x)` of spec sections 5.1 and 8: the number of binary digits of `x >= 0`. */
export declare function bitLength(x: number): number;
/** `sign(x)`: 1, 0 or -1. */
export declare function sign(x: number): number;
