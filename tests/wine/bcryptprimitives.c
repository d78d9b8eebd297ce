/*
 * Test-only stand-in for Windows' bcryptprimitives.dll, for Wine versions that lack it
 * (Debian 12's Wine 8.0). Never shipped in an FMU.
 *
 * Why: Rust's standard library for x86_64-pc-windows-gnu imports ProcessPrng from
 * bcryptprimitives.dll (the random source behind HashMap's seeds), and Windows 10 and later
 * have it, so both the FMU's DLL and the test driver fail to load under a Wine without it.
 * This DLL exports ProcessPrng and draws the bytes from RtlGenRandom (advapi32's
 * SystemFunction036), which Wine has had for long. tests/python/test_platforms.py builds it
 * with mingw-w64 and puts it beside the driver executable, where the loader looks first.
 */
#include <windows.h>

/* RtlGenRandom: exported by advapi32 under this name; not declared by every header set. */
BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length)
{
    /* SystemFunction036 takes a ULONG (32-bit) length: hand larger requests over in parts. */
    while (length > 0) {
        ULONG part = length > 0x40000000u ? 0x40000000u : (ULONG)length;
        if (!SystemFunction036(data, part)) {
            return FALSE;
        }
        data += part;
        length -= part;
    }
    return TRUE;
}
